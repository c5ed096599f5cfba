"""`lejon eval`: the 2006 report's evaluation (chapter 4.2) run, reported and plotted."""
