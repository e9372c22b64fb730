"""Assembly language: text -> :class:`Program` (see :mod:`neurovm.asm.assembler`)."""

from neurovm.asm.assembler import assemble, assemble_file
from neurovm.asm.program import Instruction, Program, SourceLoc

__all__ = ["Instruction", "Program", "SourceLoc", "assemble", "assemble_file"]
