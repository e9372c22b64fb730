"""The neural VM: codecs, the fast store-erase rule, compilation to weights, batched dynamics."""

from neurovm.nvm.capacity import CapacityError, CapacityWarning, check_capacity
from neurovm.nvm.codec import Codec, hadamard
from neurovm.nvm.compile import CompiledNVM, compile_program
from neurovm.nvm.learning import fast_store_erase, sigma, store_erase_delta
from neurovm.nvm.network import NVM
from neurovm.nvm.result import NVMRun

__all__ = [
    "NVM",
    "CapacityError",
    "CapacityWarning",
    "Codec",
    "CompiledNVM",
    "NVMRun",
    "check_capacity",
    "compile_program",
    "fast_store_erase",
    "hadamard",
    "sigma",
    "store_erase_delta",
]
