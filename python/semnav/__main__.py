"""`python -m semnav`: the `semnav` command."""

from semnav.entry import main

main()
