from liftpath.cli import main

main()
