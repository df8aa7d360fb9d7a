"""``python -m mecanav``: the ``mecanav`` command."""

from mecanav.entry import main

main()
