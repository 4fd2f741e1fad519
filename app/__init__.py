"""navplan: translate navigation instructions into behavioral robot plans."""

__version__ = "0.1.0"
