"""neurovm: a neural virtual machine that runs symbolic programs as recurrent neural networks."""

from neurovm.errors import NeurovmError

__version__ = "0.1.0"
__all__ = ["NeurovmError", "__version__"]
