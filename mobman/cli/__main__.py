from mobman.cli import main

main()
