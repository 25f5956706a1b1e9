from keqa.cli import main

main()
