"""python -m amarlc"""

from .cli import main

main()
