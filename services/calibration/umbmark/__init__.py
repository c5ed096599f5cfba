"""UMBmark (Borenstein & Feng 1996): the bidirectional square, its estimate and its report."""
