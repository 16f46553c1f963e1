"""The offline instruction parser (text → ParsedInstruction) and its parts."""

from services.reasoner.parsing.parser import InstructionParser, KnownLandmark, ParseDetail

__all__ = ["InstructionParser", "KnownLandmark", "ParseDetail"]
