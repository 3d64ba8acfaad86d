"""One set of names: a command's options are the keywords of its public call (snake case,
SI values), and the library's errors name those keywords; the command line shows them as
its options."""

from __future__ import annotations

import inspect
from pathlib import Path

import click
import pytest

from randlidar_cli.cli.errors import as_options

#: Options that choose where and how results are shown, not what is computed.
RENDERING = {"as_json", "output", "force", "plot", "dpi", "tsv", "no_color", "help"}


def _command(name: str) -> click.Command:
    from randlidar_cli.cli import cli

    return cli.get_command(click.Context(cli), name)


def test_as_options_spells_parameters_as_the_commands_options():
    command = click.Command("x", params=[click.Option(["--t-max"]), click.Option(["--t-min"]),
                                         click.Option(["--resample"], is_flag=True)])
    text = "t_max=10 ns must exceed t_min=40 ns; use resample=True (not my_t_max=3)"
    assert as_options(text, command) == ("--t-max 10 ns must exceed --t-min 40 ns; use "
                                         "--resample (not my_t_max=3)")
    assert as_options("give t_max= and t_min=", command) == "give --t-max and --t-min"
    assert as_options("no parameter here", command) == "no parameter here"


def test_a_shell_error_from_the_library_names_the_option(capsys):
    """The whole path: the library raises with ``t_max=``, the shell prints ``--t-max``
    once, exit 2 (a usage error)."""
    from randlidar_cli.cli import main

    with pytest.raises(SystemExit) as done:
        main(["interference", "--t-min", "1us", "--t-max", "10ns"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err == "randlidar: error: --t-max 10 ns must exceed --t-min 1 µs\n"


def test_interference_options_are_the_keywords_and_defaults_of_the_call():
    """Every option of ``randlidar interference`` is a keyword of ``rl.interference`` of
    the same name, and every default the option shows is the study's own
    (:class:`StudyParams`, the one place each is written)."""
    import randlidar_cli as rl
    from randlidar_cli.analysis.interference import T_MAX, T_MIN, T_POINTS, StudyParams

    command = _command("interference")
    keywords = set(inspect.signature(rl.interference).parameters) - {"progress"}
    # the two list options are parsed from text (their click names end in _text)
    options = {p.name.removesuffix("_text") for p in command.params
               if isinstance(p, click.Option)} - RENDERING
    assert options == keywords
    study = StudyParams()
    ctx = command.make_context("interference", [])
    p = ctx.params
    assert (p["modes"], p["groups"], p["channels"], p["realisations"]) == (
        study.modes, study.groups, study.channels, study.realisations)
    assert (p["radius"], p["dt"], p["window"], p["max_lag"]) == (
        study.radius_w0, study.dt_s, study.window_s, study.max_lag_s)
    assert (p["fit_min_mixed"], p["repeats"], p["seed"], p["w0"], p["fsr"]) == (
        study.fit_min_mixed, study.repeats, study.seed, study.w0_m, study.fsr_hz)
    assert tuple(float(v) for v in p["snr_text"].split(",")) == study.snr_db
    assert p["mixed_text"] is None and study.mixed is None
    assert (p["t_min"], p["t_max"], p["t_points"]) == (T_MIN, T_MAX, T_POINTS)


@pytest.mark.parametrize("name", ["range", "image", "sweep"])
def test_ranging_defaults_are_written_once(name):
    """Each ranging option a command has defaults to :class:`RangingOptions`'s value
    (the click option reads it from there; window is each command's own)."""
    from randlidar_cli.api.options import RangingOptions, names

    command = _command(name)
    ctx = command.make_context(name, ["x.bin"] if name != "image" else
                               ["x.bin", "--layout", "l.csv"])
    shared = [n for n in names() if n in ctx.params and n != "window"]
    assert {"offset", "group_index", "method", "threshold"} <= set(shared)
    assert {n: ctx.params[n] for n in shared} == {n: getattr(RangingOptions(), n)
                                                  for n in shared}


def test_range_pair_takes_the_options_object_or_its_fields():
    """``rl.range_pair(s, r, RangingOptions(...))`` is the keyword call; a field
    unknown to the options is refused, naming it."""
    import randlidar_cli as rl
    from randlidar_cli.api.options import RangingOptions

    cap = rl.read("sample_data/single/single.bin")
    by_keywords = rl.range_pair(cap["S1"], cap["R1"], window=400e-9, threshold=4.0)
    opts = RangingOptions(window=400e-9, threshold=4.0)
    assert rl.range_pair(cap["S1"], cap["R1"], opts).summary() == by_keywords.summary()
    assert by_keywords.record.parameters["threshold_db"] == 4.0
    with pytest.raises(TypeError, match="unknown ranging option.*windw"):
        rl.range_pair(cap["S1"], cap["R1"], windw=1e-7)


def test_every_type_a_public_call_returns_is_exported():
    """The return annotation of each public call names a class ``rl`` exports (and
    documents in docs/api.md), so a notebook can check and type what it gets."""
    import typing

    import randlidar_cli as rl

    api_md = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    calls = ["read", "spectrum", "autocorrelation", "range_pair", "calibrate", "crosstalk",
             "image", "sweep", "spatial", "interference", "simulate", "load_results"]
    for name in calls:
        hints = typing.get_type_hints(getattr(rl, name))
        returned = hints["return"]
        inner = typing.get_args(returned) or (returned,)
        for cls in inner:
            assert getattr(rl, cls.__name__) is cls, (name, cls)
            assert f"`{cls.__name__}`" in api_md, cls.__name__
    for cls in ("RangingOptions", "Calibration", "Layout"):
        assert f"`{cls}`" in api_md and isinstance(getattr(rl, cls), type)


def test_simulate_options_are_its_keywords():
    """``randlidar simulate``'s options are ``rl.simulate``'s keywords, by the same names
    (``--distance`` -> ``distance``, ``--snr`` -> ``snr``, ``--format`` -> ``format``),
    and a scalar stands for a repeatable option given once."""
    import randlidar_cli as rl
    from randlidar_cli.api.simulate import DEFAULTS

    command = _command("simulate")
    options = {p.name for p in command.params if isinstance(p, click.Option)} - {"help"}
    keywords = set(inspect.signature(rl.simulate).parameters) - {"progress", "params"}
    assert options == (keywords - {"scene"}) | set(DEFAULTS)
    assert not [k for k in options if k.endswith(("_s", "_m", "_hz", "_db"))]


def test_simulate_takes_one_distance_as_a_scalar(tmp_path):
    import json

    import randlidar_cli as rl

    one = rl.simulate("single", tmp_path / "a", distance=0.25, snr=10.0, duration=100e-9)
    many = rl.simulate("single", tmp_path / "b", distance=(0.25,), snr=(10.0,),
                       duration=100e-9)
    assert one.truth["channels"][0]["distance_m"] == 0.25
    assert json.dumps(one.truth["channels"]) == json.dumps(many.truth["channels"])


def test_library_errors_of_the_campaign_calls_name_parameters(capsys):
    """The same refusal in a notebook names keywords, on the shell the options."""
    import randlidar_cli as rl
    from randlidar_cli.cli import main
    from randlidar_cli.errors import DataError, OptionError

    with pytest.raises(DataError, match=r"^give both signal= and reference= \(or pairs=S:R\)$"):
        rl.batch.range("sample_data/single/single.bin", signal="S1")
    with pytest.raises(OptionError, match=r"^snr_definition=mean: .*: give noise=FILE$"):
        rl.batch.sweep("sample_data/single/single.bin", snr=[0.0], snr_definition="mean")
    with pytest.raises(SystemExit):
        main(["range", "sample_data/single/single.bin", "--signal", "S1"])
    assert capsys.readouterr().err == ("randlidar: error: give both --signal and --reference "
                                       "(or --pair S:R)\n")
    with pytest.raises(SystemExit):
        main(["range", "sample_data/single/single.bin", "--at", "1m"])
    assert capsys.readouterr().err == "randlidar: error: --at needs --calibrate FILE\n"


#: Keywords whose library default is None, "the analysis's own default, not asked for":
#: autocorr warns about a --max-lag longer than the window only when the user gave one.
LIBRARY_NONE = {("autocorr", "max-lag")}


@pytest.mark.parametrize("name", ["range", "spectrum", "autocorr", "crosstalk", "sweep",
                                  "image", "spatial", "info"])
def test_each_click_default_is_the_calls_default(name):
    """Where an option of the command is a keyword of ``rl.batch.<command>`` with a
    default, the two defaults are equal (in SI), so a notebook and the shell compute the
    same thing when neither says otherwise."""
    import randlidar_cli as rl

    command = _command(name)
    args = {"image": ["x.bin", "--layout", "l.csv"]}.get(name, ["x.bin"])
    ctx = command.make_context(name, list(args))
    call = inspect.signature(getattr(rl.batch, name)).parameters
    compared = 0
    for param in command.params:
        if not isinstance(param, click.Option):
            continue
        option = next(o for o in param.opts if o.startswith("--")).lstrip("-")
        keyword = option.replace("-", "_")
        keyword = keyword + "s" if param.multiple and keyword + "s" in call else keyword
        if keyword not in call or call[keyword].default is inspect.Parameter.empty:
            continue
        given, default = ctx.params[param.name], call[keyword].default
        if (name, option) in LIBRARY_NONE:
            assert default is None
            continue
        if param.multiple:
            given, default = tuple(given), tuple(default)
        assert given == default, (name, option, given, default)
        compared += 1
    assert compared >= 1
