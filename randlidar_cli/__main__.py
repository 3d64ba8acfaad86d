from randlidar_cli.cli import main

main()
