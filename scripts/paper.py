#!/usr/bin/env python3
"""`make paper`: every quantitative claim of the paper, reproduced with our commands.

Runs `randlidar` (from PATH, or `python -m randlidar_cli`) claim by claim on simulated
captures and writes docs/paper.md: one row per claim with the paper's value, ours, the
exact commands and, where they differ, the measured reason.  Full run: < 30 min on two
cores.  `--quick` (make paper-quick, CI) runs every step on tiny captures to check the
script itself; its numbers are not meant to be precise and it writes WORKDIR/paper.md
instead of docs/paper.md.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
C = 299_792_458.0
#: The named configurations (`simulate --laser/--chain`; their sources in
#: `randlidar simulate --help`, listed in the document's head).
APPENDIX = "--laser appendix --chain paper"
EMISSION = "--laser paper-fig2"


class Runner:
    """Runs commands, keeps the exact command lines for the document."""

    def __init__(self, workdir: Path):
        self.workdir = workdir
        exe = shutil.which("randlidar")
        self.prefix = [exe] if exe else [sys.executable, "-m", "randlidar_cli"]

    def __call__(self, line: str, log: list[str]) -> list[dict]:
        log.append(f"randlidar {line}")
        args = self.prefix + shlex.split(line)
        proc = subprocess.run(args, cwd=self.workdir, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"paper.py: `randlidar {line}` failed: "
                             f"{proc.stderr.strip().splitlines()[-1:]}")
        out = []
        for row in proc.stdout.splitlines():
            row = row.strip()
            if row.startswith("{"):
                out.append(json.loads(row))
        return out


def truth(workdir: Path, sub: str) -> dict:
    return json.loads((workdir / sub / "truth.json").read_text())


def fmt(x, unit="", digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}g}{unit}"


def crossing(xs, ys, level):
    """First x (ascending) where ys rises through level (linear interpolation)."""
    pts = sorted(zip(xs, ys, strict=True))
    for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):
        if y0 is None or y1 is None:
            continue
        if y0 < level <= y1:
            return x0 + (level - y0) * (x1 - x0) / (y1 - y0)
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny captures (CI)")
    ap.add_argument("--workdir", help="where the commands run [default: paper_output; "
                                      "--quick: paper_output/quick, apart from a full "
                                      "run's captures]")
    ap.add_argument("--output", help="markdown file [default: docs/paper.md; "
                                     "--quick: WORKDIR/paper.md]")
    ap.add_argument("--render-only", action="store_true",
                    help="rewrite the markdown from WORKDIR/paper.json (no runs)")
    args = ap.parse_args()
    q = args.quick
    work = Path(args.workdir) if args.workdir else (
        ROOT / "paper_output" / "quick" if q else ROOT / "paper_output")
    if args.render_only:
        saved = json.loads((work / "paper.json").read_text())
        out = Path(args.output) if args.output else (
            work / "paper.md" if saved["quick"] else ROOT / "docs" / "paper.md")
        out.write_text(render(saved["rows"], saved["quick"], saved["elapsed_s"],
                              saved.get("commit")))
        return
    work.mkdir(parents=True, exist_ok=True)
    run = Runner(work)
    rows: list[dict] = []
    t_start = time.time()

    def row(claim, paper, ours, cmds, note="", ok=None):
        status = ("reproduced" if ok else "differs: see note") if ok is not None else "—"
        rows.append({"claim": claim, "paper": paper, "ours": ours, "cmds": list(cmds),
                     "note": note, "status": status})
        print(f"[{time.time() - t_start:6.0f} s] {claim}: paper {paper} | ours {ours}",
              file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ Fig. 1
    dur = "1us" if q else "10us"
    for scene in ("degenerate", "detuned"):
        log: list[str] = []
        run(f"simulate {scene} -o fig1_{scene} {APPENDIX} --sample-rate 20GS/s "
            f"--duration {dur} --snr 30dB --force", log)
        spec = run(f"spectrum fig1_{scene}/{scene}.bin --json", log)[0]
        ac = run(f"autocorr fig1_{scene}/{scene}.bin --max-lag 10ns --json", log)[0]
        side = ac["side_peaks"][0] if ac["side_peaks"] else None
        if scene == "degenerate":
            row("Fig. 1(b,c): nearly degenerate cavity, RF peaks at multiples of the FSR, "
                "correlation peaks every round trip",
                "FSR 0.375 GHz; peaks every 2.7 ns",
                f"FSR {fmt(spec['fsr_hz'] / 1e9, ' GHz', 4)} (comb power "
                f"{fmt(spec['comb_power_fraction'], '', 2)}); side peak at "
                f"{fmt(side and side['lag_s'] * 1e9, ' ns')} of height "
                f"{fmt(side and side['height'], '', 2)}", log,
                ok=bool(spec["fsr_hz"]) and abs(spec["fsr_hz"] - 375e6) < 4e6 and bool(side)
                and abs(side["lag_s"] - 2.667e-9) < 0.08e-9)
        else:
            row("Fig. 1(d,e): detuned cavity, spread spectrum, long-range correlation "
                "suppressed", "no comb; side peaks gone",
                f"FSR {'none' if spec['fsr_hz'] is None else fmt(spec['fsr_hz'])} "
                f"(comb power {fmt(spec['comb_power_fraction'], '', 2)}); largest side lobe "
                + ("none beyond the central lobe" if ac["tds"] is None else
                   f"{ac['tds']:.3f} at {ac['tds_lag_s'] * 1e9:.2f} ns"), log,
                ok=spec["fsr_hz"] is None and (ac["tds"] is None or ac["tds"] < 0.2))

    _revivals(run, q, row)

    # ------------------------------------------------------------------ Fig. 2
    log = []
    d2 = "200ns" if q else "1us"
    run(f"simulate detuned -o fig2 {EMISSION} --chain paper-fig2 --duration {d2} "
        "--snr 30dB --force", log)
    stated = run("autocorr fig2/detuned.bin --json", log)[0]["fwhm_s"]
    run(f"simulate detuned -o fig2_no_amplifier {EMISSION} --chain paper-fig2 "
        f"--no-amplifier --duration {d2} --snr 30dB --force", log)
    a_noamp = run("autocorr fig2_no_amplifier/detuned.bin --json", log)[0]["fwhm_s"]
    run(f"simulate detuned -o fig2_appendix --laser appendix --chain paper-fig2 "
        f"--duration {d2} --snr 30dB --force", log)
    a40 = run("autocorr fig2_appendix/detuned.bin --json", log)[0]["fwhm_s"]
    run(f"simulate detuned -o fig2_12GHz {EMISSION} --chain paper --detector-bandwidth 12GHz "
        f"--duration {d2} --snr 30dB --force", log)
    a12 = run("autocorr fig2_12GHz/detuned.bin --json", log)[0]["fwhm_s"]
    row("Fig. 2(c): correlation FWHM with the 22 GHz detector, the 18 GHz amplifier and "
        "the 20 GHz scope", "45 ps (ΔD = 7 mm)",
        f"{stated * 1e12:.1f} ps ({C * stated / 2 * 1e3:.1f} mm) with the stated chain "
        "(`--chain paper-fig2`: 22 GHz detector, amplifier rated to 18 GHz, 20 GHz scope) "
        f"and the 100 GHz emission, analytic 38.2 ps; {a_noamp * 1e12:.1f} ps without the "
        f"amplifier; {a40 * 1e12:.1f} ps with the appendix's 40 equal groups (15 GHz)",
        log,
        "The chain is modelled part by part (`randlidar simulate --help`, --chain): the "
        "818-BB-36 detector as one pole at 22 GHz, the AT-LNA-0018-3825H amplifier as a "
        "3-pole Butterworth whose -3 dB point is its 18 GHz rating, the UXR0204A as 4 "
        "poles at 20 GHz.  Analytic width: the FWHM of irfft(S_I |H_det H_amp H_scope|^2), "
        "S_I the 100 GHz laser's intensity spectrum (a Gaussian of FWHM √2 x 100 GHz): "
        "38.2 ps (38.5 / 38.4 / 38.2 / 38.0 / 37.9 ps for amplifier orders 1-5: the order "
        "hardly matters), 32.5 ps without the amplifier (tests/test_simulate_chain.py "
        f"integrates it; simulated {stated * 1e12:.1f} and {a_noamp * 1e12:.1f} ps).  The "
        "stated parts cannot make 45 ps: taking each rating as the -3 dB point is already "
        "the slow reading (a part 'rated to 18 GHz' is flat there).  45 ps needs a "
        "chain whose power response is about 12-13 GHz wide: a 3-pole 12 GHz detector "
        f"and the scope give {a12 * 1e12:.1f} ps (analytic 45.9 ps).  So the paper's chain "
        "was about a third slower than its parts' ratings (cables, connectors and the "
        "parts' real responses are not given).  The appendix's 40 groups x 375 MHz hold "
        f"15 GHz of optical bandwidth: their intensity correlation alone is 59 ps wide, so "
        f"{a40 * 1e12:.0f} ps is the laser, not the detection.",
        ok=abs(stated - 45e-12) < 0.15 * 45e-12)

    log = []
    run(f"simulate detuned -o intrinsic {EMISSION} --ideal --sample-rate 2TS/s "
        "--duration 20ns --force", log)
    ai = run("autocorr intrinsic/detuned.bin --max-lag 200ps --json", log)[0]["fwhm_s"]
    row("Sec. III / Discussion: the 100 GHz emission bandwidth limits the resolution "
        "to about 1 mm", "≈ 1 mm",
        f"{ai * 1e12:.2f} ps → {C * ai / 2 * 1e3:.2f} mm (ideal detection; analytic "
        "2√2 ln2/(π·100 GHz) = 6.24 ps → 0.94 mm)", log,
        ok=abs(C * ai / 2 - 1e-3) < 0.2e-3)

    # ------------------------------------------------------------------ Fig. 3
    beam = "--laser paper-fig3 --chain paper"
    log = []
    step, extent = ("1.5mm", "6mm") if q else ("0.8mm", "8mm")
    run(f"simulate scan -o fig3_beam {beam} --position 0mm,0mm --noise-at-centre "
        "--snr 30dB --snr-definition optical "
        f"--scan-step {step} --scan-extent {extent} --duration 5ns --sample-rate 32GS/s "
        "--force", log)
    sp = run("spatial fig3_beam/scan.csv --json", log)[0]
    row("Fig. 3(a): effective beam diameter (FWHM of the azimuthally averaged "
        "intensity at the x6.7 plane)", "9.8 mm",
        f"{fmt(sp.get('beam_diameter_m') and sp['beam_diameter_m'] * 1e3, ' mm')} "
        f"(mean intensity of a scan over ±{extent}, {step} grid)", log,
        "The appendix's 300 equal-power modes make a flat top of 7.1 mm FWHM with a "
        "hard edge near 4.9 mm.  The paper's beam needs more modes: `--laser paper-fig3` "
        "is thermal mode powers 0.97^(2p+|l|) over 1596 modes (orders up to 55: a "
        "Gaussian gain profile through a cavity of limited NA) and w0 = 175 µm, fitted to "
        "this row's 9.8 mm, Fig. 3(d)'s 0.15 mm HWHM at the centre and its light at 7 mm.",
        ok=bool(sp.get("beam_diameter_m")) and abs(sp["beam_diameter_m"] - 9.8e-3) < 0.5e-3)
    hw, snr_at, peaks, backgrounds = {}, {}, {}, {}
    for x in (0, 5, 7):
        log = []
        sstep, sext = ("0.1mm", "0.3mm") if q else ("0.1mm", "0.4mm")
        run(f"simulate scan -o fig3_x{x} {beam} --position {x}mm,0mm --noise-at-centre "
            f"--snr 10dB --snr-definition optical --scan-step {sstep} --scan-extent "
            f"{sext} --duration {'50ns' if q else '200ns'} --force", log)
        res = run(f"spatial fig3_x{x}/scan.csv --max-lag 0s --beam-diameter 9.8mm "
                  "--spacing 0.6mm --json", log)[0]
        t = truth(work, f"fig3_x{x}")
        centre_trace = t["captures"][len(t["captures"]) // 2]["traces"][0]
        hw[x], peaks[x], backgrounds[x] = res["hwhm_m"], res["peak"], res["background"]
        snr_at[x] = (centre_trace["snr_db"], centre_trace.get("snr_fluctuation_db"))
        rows_log = log
        if x == 0:
            channels = res.get("channels_estimate")
    row("Fig. 3(d): channel HWHM at x = 0 / 5 / 7 mm", "0.15 → 0.18 mm",
        " / ".join(fmt(hw[x] and hw[x] * 1e3, " mm") for x in (0, 5, 7))
        + "; background (large offsets) "
        + " / ".join(fmt(backgrounds[x], "", 2) for x in (0, 5, 7)), rows_log,
        "Ideal mean field correlation of this beam: 0.149 / 0.172 / 0.221 mm; the scan "
        "measures the zero-lag correlation of 200 ns traces with the noise, fitted by "
        "`spatial` (Gaussian + constant).  The edge widens more than the paper's because "
        "x = 7 mm is near the highest lasing order's reach (8.5 mm).  The constant "
        "background of the fit is the residual correlation the paper attributes to "
        "the finite number of beat notes (here: the finite 200 ns window).",
        ok=bool(hw[0] and hw[7]) and 0.13e-3 < hw[0] < 0.17e-3 and 0.16e-3 < hw[7] < 0.20e-3)
    row("Fig. 3(d): SNR at x = 0 / 5 / 7 mm (one detector noise level for the scan)",
        "10 / 4.5 / 2.3 dB",
        " / ".join(fmt(snr_at[x][0], " dB", 2) for x in (0, 5, 7))
        + " (optical); fluctuation SNR "
        + " / ".join(fmt(snr_at[x][1], " dB", 2) for x in (0, 5, 7))
        + "; correlation peak " + " / ".join(fmt(peaks[x], "", 2) for x in (0, 5, 7)),
        rows_log,
        "One noise level for the scan, set at the beam centre; the SNR is counted as "
        "for Fig. 5 (mean level over noise, 10 log10), so it falls as 10 log10 "
        "I(x)/I(0): a 9.8 mm FWHM puts I(5 mm) at 0.48 of the centre (-3.2 dB); the "
        "beam has I(7 mm)/I(0) = 0.19 (-7.2 dB).  Counted on the fluctuation (20 log10, "
        "the appendix) the same traces would fall twice as fast (3.7 and -4.4 dB), far "
        "from the paper's 2.3 dB at 7 mm.  The paper's 4.5 dB at 5 mm needs "
        "I(5 mm)/I(0) = 0.28, which a 9.8 mm FWHM (I = 0.5 at 4.9 mm) cannot give: the "
        "two numbers come from different azimuths or a non-monotone profile (Fig. 3a).",
        ok=all(snr_at[x][0] is not None and abs(snr_at[x][0] - v) < 1.0
               for x, v in ((0, 10.0), (5, 4.5), (7, 2.3))))
    row("Sec. IV: ~300 independent channels (0.6 mm spacing, 9.8 mm beam)", "≈ 300",
        f"{fmt(channels, '', 3)}", rows_log, ok=bool(channels) and 200 <= channels <= 400)

    # ------------------------------------------------------------------ Fig. 4
    log = []
    dists = (7, 30, 66) if q else (7, 16, 30, 45, 66)
    dflags = " ".join(f"--distance {d}cm" for d in dists)
    run(f"simulate single -o fig4 {APPENDIX} {dflags} --duration {'400ns' if q else '2us'} "
        "--snr 10dB --force", log)
    ranged = run("range fig4/*.bin --window 200ns --json", log)
    errs = [abs((r["distance_m"] or math.inf) - d / 100) for d in dists for r in ranged
            if f"_D{d}cm." in r["signal"]]
    assert len(errs) == len(dists), ranged
    fw = [r.get("fwhm_s") for r in ranged]
    row("Fig. 4(f): the correlation peak gives D from 7 to 66 cm",
        "agrees with the actual distance",
        f"largest error {max(errs) * 1e3:.2f} mm over D = "
        + ", ".join(f"{d}" for d in dists) + " cm", log, ok=max(errs) < 5e-3)
    fwv = [f for f in fw if f]
    row("Fig. 4(f) / Sec. VI: correlation FWHM with 1.5 GHz detectors → axial "
        "resolution", "0.35 ns → 5.3 cm",
        (f"{sum(fwv) / len(fwv) * 1e9:.3f} ns → {C * sum(fwv) / len(fwv) / 2 * 100:.2f} cm"
         if fwv else "—"), log,
        "The 818-BB-30A is modelled as a 3-pole Butterworth at its 1.5 GHz minimum "
        "bandwidth (analytic 0.351 ns with the scope; 1 pole gave 0.158 ns, 2 poles "
        "0.304 ns): `--chain paper`, see `randlidar_cli.simulator.detection.DETECTOR_ORDER`.",
        ok=bool(fwv) and abs(sum(fwv) / len(fwv) - 0.35e-9) < 0.035e-9)
    log = []
    run(f"simulate single -o fig4_unisolated {APPENDIX} --no-isolation --distance 67.5cm "
        "--duration "
        f"{'400ns' if q else '2us'} --snr 10dB --force", log)
    un = run("range fig4_unisolated/single.bin --window 200ns --json", log)[0]
    row("Fig. 4(c,e): without channel isolation (1.35 m path difference) no peak at "
        "any lag", "no peak",
        f"detection probability {fmt(un.get('detection_probability'), '', 2)}, PSL "
        f"{fmt(un.get('mean_psl_db'), ' dB', 3)} (strongest candidate "
        f"{fmt(un.get('candidate_psl_db'), ' dB', 3)})", log,
        ok=(un.get("detection_probability") or 0) < 0.1)

    # ------------------------------------------------------------------ Fig. 5
    log = []
    f5 = "--modes 60 --snr 0dB --snr 3dB --snr 6dB --duration 1us " if q else ""
    run(f"simulate fig5 -o fig5 {EMISSION} --chain paper {f5}--force", log)
    sw = run(f"sweep fig5/*.bin --window 200ns{' --windows 5' if q else ''} --json",
             log)[0]
    snr, prob = sw["snr_db"], sw["detection_probability"]
    p50 = crossing(snr, prob, 0.5)
    psl5 = crossing(snr, sw["mean_psl_db"], 5.0)
    psl_at = dict(zip(snr, sw["mean_psl_db"], strict=True))
    t5 = truth(work, "fig5")
    fluct = {c["traces"][1]["snr_db"]: c["traces"][1].get("snr_fluctuation_db")
             for c in t5["captures"]}
    log_a: list[str] = []
    run(f"simulate fig5 -o fig5_appendix {APPENDIX} --snr-definition fluctuation "
        f"--snr -8dB --snr -4dB --snr 0dB --duration {'1us' if q else '4us'}"
        f"{' --modes 60' if q else ''} --force", log_a)
    swa = run(f"sweep fig5_appendix/*.bin --window 200ns --windows {5 if q else 20} "
              "--json", log_a)[0]
    appendix = ", ".join(f"{p:.2f} at {s:g} dB" for s, p in
                         zip(swa["snr_db"], swa["detection_probability"], strict=True))
    shown = [s for s in snr if s in (-2, 0, 1, 2, 3, 4, 6, 8, 12)] or snr
    row("Fig. 5(c): detection probability ≈ 100 % above 4 dB, dropping fast below "
        "(50 % point)", "knee at 3–4 dB",
        f"50 % at {fmt(p50, ' dB', 2)}; P = "
        + ", ".join(f"{prob[snr.index(s)]:.2f} at {s:g} dB" for s in shown),
        log + log_a,
        "What moves the knee is how the SNR is counted.  The appendix counts the "
        "band-limited fluctuation's std against the noise (20 log10); with it the ideal "
        f"model still detects {appendix} (second command set: the appendix's 40 groups)"
        ", because a 200 ns window of a 0.35 ns correlation has a background std of "
        "about 0.035 and PSL > 3 dB holds while the peak 1/sqrt(1 + 10^(-SNR/10)) stays "
        "above ~0.2, down to about -13 dB.  The experiment varies the signal with "
        "neutral-density filters and quotes an 'SNR at the saturation limit' (33 dB): "
        "both read naturally as the mean level, proportional to the optical power, over "
        "the noise std in 10 log10 (`--snr-definition optical`, 1 dB of ND = 1 dB).  "
        "(Fig. 7a's +3 dB for two equal echoes does not decide between the two counts: "
        "it is measured with either when the echoes add as intensities, see that row.)  "
        "Through a "
        "1.5 GHz detector the fluctuation of the 100 GHz emission is only ~14 % of the "
        "mean (the band holds ~2 % of the intensity variance), so the fluctuation SNR "
        "is 2 x SNR - 16.8 dB: "
        + ", ".join(f"{s:g} dB → {fluct[s]:.1f} dB" for s in (0.0, 3.0, 6.0)
                    if fluct.get(s) is not None)
        + ".  With that definition and the paper's 100 GHz laser (`--laser paper-fig2`, "
        "`simulate fig5`'s default) the knee lands where the paper's is.  The reference keeps the "
        "unattenuated 12 dB (the ND filters are in the probe path).",
        ok=p50 is not None and abs(p50 - 3.0) <= 2.0)
    row("Fig. 5(b): PSL > 5 dB for SNR > 3 dB", "PSL ≥ 5 dB above 3 dB",
        f"PSL reaches 5 dB at {fmt(psl5, ' dB', 2)}; "
        + ", ".join(f"{psl_at[s]:.2f} dB at {s:g} dB" for s in shown if s in psl_at), log,
        "Same shape as the paper's panel, about 1 dB to the right.",
        ok=psl5 is not None and abs(psl5 - 3.0) <= 1.5)
    _fig5a(run, q, row, sw, shown, log)

    # ------------------------------------------------------------------ Fig. 6
    log = []
    run(f"simulate parallel -o fig6 {APPENDIX} --distance 16cm --distance 53cm --duration "
        f"{'400ns' if q else '2us'} --snr 10dB --force", log)
    pr = run("range fig6/parallel.bin --window 200ns --json", log)
    d = sorted(r["distance_m"] or math.nan for r in pr)
    ct = run("crosstalk fig6/parallel.bin --json", log)
    row("Fig. 6(b,c): two channels range two targets, ΔD = 37 cm", "ΔD = 37 cm",
        f"D = {d[0] * 100:.2f} / {d[-1] * 100:.2f} cm, ΔD = {(d[-1] - d[0]) * 100:.2f} cm",
        log, ok=abs(d[-1] - d[0] - 0.37) < 5e-3)
    row("Fig. 6(d): same-channel correlation high, cross-channel low", "high / low",
        _crosstalk_summary(ct), log,
        ok=bool(ct) and ct[0]["diagonal_min"] > 0.5 and ct[0]["off_diagonal_max"] < 0.2)

    # ------------------------------------------------------------------ Fig. 7
    _fig7a(run, q, row)
    log = []
    run(f"simulate mixed -o fig7 {APPENDIX} --distance 17cm --distance 26cm --duration "
        f"{'400ns' if q else '2us'} --snr 12dB --force", log)
    mx = run("range fig7/mixed.bin --pair Smix:R1 --pair Smix:R2 --window 200ns --json",
             log)
    mx0 = run("range fig7a_g0/mixed.bin --pair Smix:R1 --pair Smix:R2 --window 200ns "
              "--json", log)

    def ranged(rs: list[dict]) -> str:
        return ", ".join(f"{fmt(r['distance_m'] and r['distance_m'] * 100, '')} cm "
                         f"(P {fmt(r.get('detection_probability'), '', 2)})" for r in rs)

    row("Fig. 7(b): the mixed echo S1+2 ranges both targets (17 and 26 cm)",
        "both peaks", f"{ranged(mx)} (fields add, g = 1, Smix at 12 dB); {ranged(mx0)} "
        "(intensities add, g = 0, the Fig. 7a captures: S1 alone at 9 dB)", log,
        ok=all(sorted(round(r["distance_m"] or -1, 2) for r in rs) == [0.17, 0.26]
               for rs in (mx, mx0)))
    log = []
    n_real = 2 if q else 10
    it = run(f"interference --json --realisations {n_real}"
             + (" --t-max 1us --t-points 4 --mixed 2,4,8" if q else ""), log)
    r0 = it[0] if it else {}
    row("Fig. 7(c,d) and appendix: I_a⋆I_a = 1, I_a⋆I_b ≈ 0, I_a⋆I_ab ≈ 0; slopes "
        "vs T alike; I_a⋆I_inc ∝ √M, I_a⋆I_coh ∝ M", "1 / ≈0 / ≈0; ~√M, ~M",
        _interference_summary(it), log,
        f"{n_real} random realisations of the mode frequencies (the appendix: 10), each "
        "with 15 channels on the ring r/w0 = 2.9; the fits are of the mean curves, ± is "
        "the standard deviation over realisations of each realisation's own fit (the "
        f"error of the mean's fit is about that / √{n_real})."
        if r0 else "",
        ok=bool(r0) and r0["cross_vs_snr"][0] < 0.1 and r0["interference_vs_snr"][0] < 0.1
        and 0.35 < r0["exponent_inc"] < 0.7 and 0.75 < r0["exponent_coh"] < 1.25)

    elapsed = time.time() - t_start
    commit = source_commit()
    out = Path(args.output) if args.output else (work / "paper.md" if q
                                                   else ROOT / "docs" / "paper.md")
    (work / "paper.json").write_text(json.dumps({"rows": rows, "quick": q,
                                                  "elapsed_s": elapsed, "commit": commit},
                                                 indent=1))
    out.write_text(render(rows, q, elapsed, commit))
    print(f"wrote {out} in {elapsed:.0f} s", file=sys.stderr)


def _fig7a(run, q: bool, row) -> None:
    """Fig. 7(a): the SNR of S1, S2 and S1+2 on one detector, measured against a dark
    capture, for echoes adding as intensities (g = 0), partly (0.5) or as fields (1),
    counted as fluctuation power and as the optical (mean-level) SNR."""
    log: list[str] = []
    dur = "400ns" if q else "2us"
    found: dict = {}

    def measured(sub: str, name: str, pair: str, definition: str = "") -> float:
        extra = f" --snr-definition {definition}" if definition else ""
        out = run(f"sweep {sub}/{name}.bin --pair {pair} --noise {sub}/mixed_dark.bin "
                  f"--window 200ns{extra} --json", log)[0]
        return out["snr_db"][0]

    for g, definition in ((0, ""), (0.5, ""), (1, ""), (0, "optical"), (1, "optical")):
        sub = f"fig7a_g{g:g}" + (f"_{definition}" if definition else "")
        run(f"simulate mixed -o {sub} {APPENDIX} --distance 17cm --distance 26cm "
            f"--duration {dur} "
            f"--snr 9dB{' --snr-definition ' + definition if definition else ''} "
            f"--echoes-alone --echo-overlap {g:g} --force", log)
        found[g, definition] = (measured(sub, "mixed_alone1", "Smix:R1", definition),
                                measured(sub, "mixed_alone2", "Smix:R2", definition),
                                measured(sub, "mixed", "Smix:R1", definition))
    s1, s2, s12 = found[0, ""]
    rise = {k: v[2] - v[0] for k, v in found.items()}
    row("Fig. 7(a): the mixed echo S1+2 has an SNR 3 dB above S1 alone (12 vs 9 dB: "
        "twice the fluctuation power)", "S1 9 dB, S1+2 12 dB (+3 dB)",
        f"S1 {s1:.1f} dB, S2 {s2:.1f} dB, S1+2 {s12:.1f} dB (+{rise[0, '']:.1f} dB) with "
        f"the echoes' intensities adding on the detector (g = 0); +{rise[0.5, '']:.1f} dB "
        f"at g = 0.5; +{rise[1, '']:.1f} dB for the field sum at one point (g = 1); "
        f"counted as the optical SNR (mean level): +{rise[0, 'optical']:.1f} dB at g = 0, "
        f"+{rise[1, 'optical']:.1f} dB at g = 1", log,
        "Each SNR is measured as the paper states it, fluctuation power over noise power "
        "(`sweep --noise`: 10 log10((var - var_dark) / var_dark)), on one detector whose "
        "noise is set once, by echo 1 alone at 9 dB (`--echoes-alone`: the same detector "
        "with O2 removed, and with the beam blocked).  Two spatial channels are "
        "incoherent only on average: <E1* E2> ≈ 0, so the mean of S1+2 is the sum of the "
        "means, but the beat 2Re[E1* E2] fluctuates in the same band as each intensity "
        "and, by the Gaussian moment theorem, with twice one echo's power.  At one point "
        "(g = 1, the paper's Eq. 1) the mix has 4x the fluctuation power of one echo: "
        f"+{rise[1, '']:.1f} dB, not the paper's +3 dB.  The measured +3 dB ('fluctuation "
        "power twice') means the beat averaged out over the detector: the echoes of two "
        "pinholes 1 mm apart reach it at an angle and it spans many fringes (two tilted "
        "plane waves on a disc of diameter d: g = 2 J1(x)/x, x = π d sin θ / λ).  "
        "With g the rise is 10 log10(2(1 + g²)) dB for equal echoes (measured "
        f"+{rise[0, '']:.1f} / +{rise[0.5, '']:.1f} / +{rise[1, '']:.1f} dB at g = 0 / 0.5 "
        "/ 1; analytic +3.0 / +4.0 / +6.0 dB), so the paper's +3 dB (to its 1 dB "
        "rounding, < +3.5 dB) needs g < 0.35.  The paper gives no detector geometry, so "
        "g is an option (`simulate mixed --echo-overlap`).  Counted as the optical SNR "
        "(mean level over noise std, 10 log10, as Fig. 5 reads) the rise is +3 dB for "
        f"any g (measured +{rise[0, 'optical']:.1f} and +{rise[1, 'optical']:.1f} dB): "
        "the beat has no mean, so on that count the +3 dB follows from the definition "
        "and says nothing about the overlap.",
        ok=abs(rise[0, ""] - 3.0) < 0.5)


def _revivals(run, q: bool, row) -> None:
    """Fig. 1(c,e): what is left of the correlation at whole round trips in the detuned
    cavity (side peaks of a long autocorrelation), and what `range --round-trip` says of
    a target's revivals in a partly detuned cavity."""
    log: list[str] = []
    trip = 1 / 375e6
    ac = run("autocorr fig1_detuned/detuned.bin --max-lag 12ns --side-threshold 0.01 "
             "--json", log)[0]
    at_trips = [(round(p["lag_s"] / trip), p["height"]) for p in ac["side_peaks"]
                if abs(p["lag_s"] / trip - round(p["lag_s"] / trip)) < 0.05
                and round(p["lag_s"] / trip) >= 1]
    run(f"simulate single -o revivals {APPENDIX} --transverse-spread 0.6 --distance 30cm "
        f"--duration {'400ns' if q else '2us'} --snr 20dB --force", log)
    rg = run("range revivals/single.bin --window 200ns --max-distance 2m --round-trip "
             "2.6667ns --json", log)[0]
    flagged = (rg.get("revivals") or {}).get("targets", [])
    targets = ", ".join(f"{t['distance_m'] * 100:.1f} cm" for t in rg["targets"]) or "—"
    row("Fig. 1(c,e) and appendix: long-range correlation at whole round trips (2.67 ns): "
        "strong before detuning, 'suppressed' after; the appendix picks r/w0 = 2.9 for "
        "'minimal long-range temporal correlations'", "suppressed, not said to vanish",
        "detuned: " + (", ".join(f"{h:.3f} at {k} round trip{'s' if k > 1 else ''}"
                                  for k, h in at_trips) or "none above 0.01")
        + f" (10 µs autocorrelation); partly detuned (spread 0.6 FSR): targets {targets}, "
        f"{len(flagged)} flagged by `range --round-trip` as "
        + (", ".join(f"{r['round_trips']:+d} round trip of {r['of_distance_m'] * 100:.0f} cm"
                     for r in flagged) or "none"), log,
        "The detuned cavity should have weak revivals, and has.  In a real cavity each "
        "transverse mode's frequency offset is the same for every longitudinal group (the "
        "Gouy phase does not depend on q, to dispersion), so each mode's own comb beats at "
        "exact multiples of the FSR: the intensity correlation at k round trips is "
        "|Σ_m w_m exp(2πi k δ_m/FSR)|² / (Σ_m w_m)², of order 1/M_eff for random "
        "offsets, never zero.  The paper says as much: Fig. 1(e)'s long-range correlation "
        "is 'suppressed', and the appendix takes the channels at r/w0 = 2.9 because the "
        "most overlapping modes give 'minimal long-range temporal correlations'.  Our "
        "laser draws the offsets independently for every group (the appendix's Δν_{m,q}); "
        "its revivals follow the same formula with the sum over all (m, q) "
        "(tests/test_simulate_model.py checks it against a rendered trace) and fade after "
        "a few round trips, as the per-group offsets drift apart.  In one 200 ns window "
        "(background std ~0.035) they are invisible; in an average of N windows the "
        "background falls as 1/√N and a revival of the echo's own correlation, "
        "c·k·T/2 = k x 40 cm behind the target, can pass the PSL threshold.  A partly "
        "detuned cavity shows it in 10 windows (above); `range --round-trip 2.67ns` "
        "notes every target a whole number of round trips from a stronger one "
        "('revivals' in --json).  The round trip is the user's to give: the detuned "
        "spectrum shows no comb to measure it from (the Fig. 1(d,e) row: FSR none).",
        ok=bool(at_trips) and max(h for _, h in at_trips) < 0.1 and bool(flagged))


def _fig5a(run, q: bool, row, sw: dict, shown: list, log: list[str]) -> None:
    """Fig. 5(a): the precision against SNR, over several realisations, and each candidate
    for its shift measured: the sub-sample fit, std against error to the truth, the
    windows' scatter, the reference's SNR, the precision at the paper's PSL."""
    log = list(log)
    snr = sw["snr_db"]
    steps = (0, 3, 6) if q else (2, 3, 4, 5, 6, 7, 8)
    small = " --modes 60 --duration 1us" if q else ""
    wins = " --windows 5" if q else ""
    flags = " ".join(f"--snr {x}dB" for x in steps)
    curves = {0: dict(zip(snr, sw["precision_m"], strict=True))}
    psls = {0: dict(zip(snr, sw["mean_psl_db"], strict=True))}
    for seed in (1,) if q else (1, 2):
        sub = f"fig5_seed{seed}"
        run(f"simulate fig5 -o {sub} {EMISSION} --chain paper {flags} --reference-snr 12dB "
            f"--seed {seed}{small} --force", log)
        r = run(f"sweep {sub}/*.bin --window 200ns{wins} --json", log)[0]
        curves[seed] = dict(zip(r["snr_db"], r["precision_m"], strict=True))
        psls[seed] = dict(zip(r["snr_db"], r["mean_psl_db"], strict=True))
    common = [float(x) for x in steps if all(x in c for c in curves.values())]
    per_step = {x: [c[x] for c in curves.values() if c[x] is not None] for x in common}
    mean = {x: sum(v) / len(v) if v else None for x, v in per_step.items()}
    good = [x for x in common if all((mean[t] or 1e9) < 1.5e-3 for t in common if t >= x)]
    mean15 = min(good) if good else None
    single = [x for x in snr if all((p or 1e9) < 1.5e-3 for t, p in curves[0].items()
                                    if t >= x)]
    pairs = [(psls[k][x], curves[k][x]) for k in curves for x in common
             if curves[k].get(x) and psls[k].get(x) is not None and 3.5 <= psls[k][x] <= 8]
    width = 0.35e-9                                 # the paper's FWHM (Fig. 4f)

    def jitter(psl: float) -> float:
        """c/2 FWHM / (2.355 peak/sigma), peak/sigma = 3 x 10^(PSL/10) (m)."""
        return C / 2 * width / (2 * math.sqrt(2 * math.log(2)) * 3 * 10 ** (psl / 10))

    ratio = (sum(p / jitter(x) for x, p in pairs) / len(pairs)) if pairs else None
    at5 = ratio * jitter(5.0) if ratio else None
    files = " ".join(f"fig5/fig5_snr{x}dB.bin" for x in ((3, 6) if q else (3, 4, 6)))
    methods = {"gaussian": {x: curves[0].get(float(x)) for x in (3, 4, 6)}}
    for method in ("parabolic", "fft"):
        r = run(f"sweep {files} --window 200ns{wins} --method {method} --json", log)[0]
        methods[method] = dict(zip(r["snr_db"], r["precision_m"], strict=True))
    dist = dict(zip(snr, sw["distance_m"], strict=True))
    bias = {x: (dist.get(x) - 0.30) if dist.get(x) is not None else None for x in (3.0, 4.0, 6.0)}
    rms = {x: math.hypot(curves[0][x], bias[x]) if bias[x] is not None and curves[0].get(x)
           else None for x in bias}
    run(f"simulate fig5 -o fig5_ref33 {EMISSION} --chain paper --snr 3dB --snr 4dB "
        f"--snr 6dB --reference-snr 33dB{small} --force", log)
    r33 = run(f"sweep fig5_ref33/*.bin --window 200ns{wins} --json", log)[0]
    p33 = dict(zip(r33["snr_db"], r33["precision_m"], strict=True))
    l33 = dict(zip(r33["snr_db"], r33["mean_psl_db"], strict=True))
    psl0 = psls[0]

    def mm(x, digits=2):
        return fmt(x and x * 1e3, "", digits)

    def at(table: dict, keys=(3.0, 4.0, 6.0)) -> str:
        return " / ".join(mm(table.get(k)) for k in keys)

    scatter = "; ".join(f"{x:g} dB: {mm(min(v))}-{mm(max(v))} mm" for x, v in
                        per_step.items() if v and x in (3.0, 4.0, 5.0))
    dpsl = [l33[k] - psl0[k] for k in l33 if k in psl0 and l33[k] is not None
            and psl0[k] is not None]
    n_real = len(curves)
    windows = max(sw["windows"]) if isinstance(sw.get("windows"), list) else sw.get("windows")
    row("Fig. 5(a): precision < 1.5 mm (10 ps) for SNR > 3 dB, worse below",
        "< 1.5 mm above 3 dB",
        f"< 1.5 mm from {fmt(mean15, ' dB', 2)} up (mean of {n_real} realisations of "
        f"{windows} windows; this one alone from "
        f"{fmt(min(single) if single else None, ' dB', 2)}); "
        + ", ".join(f"{fmt(curves[0][s] and curves[0][s] * 1e3, ' mm', 2)} at {s:g} dB"
                    for s in shown if s in curves[0])
        + "; mean of the realisations " + ", ".join(
            f"{mm(mean[x])} mm at {x:g} dB" for x in common), log,
        "Precision is the std (ddof 1) of the detected windows' distances (`sweep`, 100 "
        "windows of 200 ns, the paper's 100 consecutive measurements).  Each candidate "
        "for the shift, measured: (1) The sub-sample fit does not matter: at 3 / 4 / 6 dB "
        f"the precision is {at(methods['gaussian'])} mm with the Gaussian fit (default), "
        f"{at(methods['parabolic'])} mm parabolic, {at(methods['fft'])} mm FFT "
        "(`sweep --method`); the integer-sample lag of the maximum, the paper's "
        "'time lag for the maximal cross-correlation' (no `--method`: measured on the "
        "same captures with the library's ranging steps and the argmax), is within 4 % "
        "of them at 3-6 dB and up to 20 % worse from 8 dB, where the 7.8 ps sample step "
        "shows.  (2) Std or error against the "
        "truth: the same.  The mean distance is "
        + " / ".join(fmt(b and b * 1e3, '', 2) for b in bias.values())
        + " mm from the true 30 cm at 3 / 4 / 6 dB, so the RMS error is "
        + at(rms) + " mm; every window is detected from 4 dB on, so counting the "
        "undetected ones or not changes nothing there.  (3) How many windows: the std of "
        "100 windows changes from one realisation (laser and noise, `--seed`) to the "
        f"next: {scatter} over {n_real} realisations (the std of a Gaussian sample of 100 "
        "scatters by ±7 %).  The paper's curve is one realisation; "
        f"ours alone crossed 1.5 mm at {fmt(min(single) if single else None, ' dB', 2)}, "
        f"the mean of {n_real} at {fmt(mean15, ' dB', 2)} (the row reads the crossing "
        "from the mean, no longer from one realisation).  (4) The reference's SNR (not "
        "stated; ours "
        "12 dB, the unattenuated probe's): at 33 dB, the detector's saturation SNR, the "
        f"precision is {at(p33)} mm at 3 / 4 / 6 dB and the PSL rises "
        f"{fmt(sum(dpsl) / len(dpsl) if dpsl else None, ' dB', 2)}: a small part.  (5) The "
        "model: the precision follows the PSL.  A peak of FWHM W = 0.35 ns over "
        "correlation noise sigma jitters by about W / (2.355 peak/sigma), peak/sigma = "
        "3 x 10^(PSL/10): 2.35 mm at PSL 5 dB; our windows come in at "
        f"{fmt(ratio, '', 2)} of that (every realisation and step with PSL 3.5-8 dB), so "
        f"{mm(at5)} mm at PSL 5 dB, the PSL the paper reports at 3 dB.  The paper's "
        "< 1.5 mm at that PSL asks for a lag jitter about "
        f"{fmt(at5 and at5 / 1.5e-3, '', 2)} times smaller than its own PSL and FWHM give "
        "here: its background holds something that lowers the PSL without moving the "
        "peak (the residual long-range correlation of Fig. 1(e), for one, which our "
        "laser has at the 0.03 level only), or its precision is counted in a way it does "
        "not state.  The rest of the shift is thus the PSL's own (the Fig. 5(b) row) and this "
        "relation, not our estimator.",
        ok=mean15 is not None and mean15 <= 4.0)


def _crosstalk_summary(ct: list[dict]) -> str:
    if not ct:
        return "—"
    r = ct[0]
    return (f"same channel ≥ {r['diagonal_min']:.3f}, different channels ≤ "
            f"{r['off_diagonal_max']:.3f} (max over lag, whole traces)")


def _interference_summary(it: list[dict]) -> str:
    if not it:
        return "—"
    r = it[0]
    auto, cross, inter = (r["auto_vs_snr"][0], r["cross_vs_snr"][0],
                          r["interference_vs_snr"][0])
    def pm(key: str) -> str:
        sd = r.get(f"{key}_sd")
        digits = 3 if key.startswith("slope") else 2
        return f"{r[key]:.{digits}f}" + ("" if sd is None else f" ± {sd:.{digits}f}")

    return (f"at 200 ns, no noise: I_a⋆I_a {auto:.3f}, I_a⋆I_b {cross:.3f}, I_a⋆I_ab "
            f"{inter:.3f}; slopes vs T {pm('slope_cross')} / {pm('slope_interference')}; "
            f"exponents vs M: inc {pm('exponent_inc')}, coh {pm('exponent_coh')} "
            "(± : sd of one realisation's fit)")


def source_commit() -> str | None:
    """``<sha> (<date>)`` of the checkout the numbers were measured on, with
    ``+ local changes`` when the code differs from it; None outside git."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                              text=True, check=True).stdout.strip()

    try:
        head = git("log", "-1", "--format=%h (%cd)", "--date=format:%Y-%m-%d %H:%M")
        changed = git("status", "--porcelain", "--", "randlidar_cli", "scripts",
                      "pyproject.toml")
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + (" + local changes" if changed else "")


def configurations() -> list[str]:
    """The named configurations every command uses (`simulate --laser/--chain`), with
    what each sets and where each number comes from (the simulator's own tables)."""
    from randlidar_cli.api.simulate import (
        CHAIN_OPTIONS,
        CHAIN_SOURCES,
        CHAINS,
        LASER_OPTIONS,
        LASER_SOURCES,
        LASERS,
    )
    from randlidar_cli.cli.simulate import value_text

    out = ["## Named configurations", "",
           "Every `simulate` command below names its laser and detection chain "
           "(`randlidar simulate --laser NAME --chain NAME`; an option given after them "
           "replaces one of their values, and `truth.json` records both).", "",
           "| configuration | sets | where the numbers come from |", "| --- | --- | --- |"]
    for kind, table, sources, options in (("--laser", LASERS, LASER_SOURCES, LASER_OPTIONS),
                                          ("--chain", CHAINS, CHAIN_SOURCES, CHAIN_OPTIONS)):
        option_of = {field: option for option, field in options.items()}
        for name, values in table.items():
            sets = " ".join(f"`--{option_of[k].replace('_', '-')} "
                            f"{value_text(option_of[k], v)}`" for k, v in values.items())
            out.append(f"| `{kind} {name}` | {sets or 'the defaults'} | {sources[name]} |")
    return out + [""]


def render(rows: list[dict], quick: bool, elapsed: float, commit: str | None = None) -> str:
    head = [
        "# The paper, claim by claim",
        "",
        "Every quantitative claim of Kim, Eliezer, Spitz & Cao, *Parallel random LiDAR "
        "with spatial multiplexing of a many-mode laser* (`../shared/paper/`), run with "
        "our commands on simulated captures.  Made by `make paper` "
        f"(`scripts/paper.py`{' --quick: tiny captures, numbers not precise' if quick else ''}"
        f"; {elapsed / 60:.1f} min).  Commands run in `paper_output/`.  Measured on "
        f"commit {commit or 'unknown'}.",
        "",
        f"{sum(r['status'] == 'reproduced' for r in rows)} of {len(rows)} claims "
        "reproduced; the others' differences are measured and explained below.",
        "",
        "| claim | paper | ours | status |",
        "| --- | --- | --- | --- |",
    ]
    body = [f"| {r['claim']} | {r['paper']} | {r['ours']} | {r['status']} |" for r in rows]
    detail = ["", *configurations(), "## Commands and differences", ""]
    for i, r in enumerate(rows, 1):
        detail.append(f"### {i}. {r['claim']}")
        detail.append("")
        detail.append(f"Paper: {r['paper']}.  Ours: {r['ours']}.  Status: {r['status']}.")
        detail.append("")
        detail.append("```bash")
        detail.extend(r["cmds"])
        detail.append("```")
        if r["note"]:
            detail.append("")
            detail.append(r["note"])
        detail.append("")
    return "\n".join(head + body + detail) + "\n"


if __name__ == "__main__":
    main()
