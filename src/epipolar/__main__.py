"""``python -m epipolar`` runs the command-line tool."""

from epipolar.cli import main

main()
