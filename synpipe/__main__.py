from synpipe.cli import main

main()
