"""The hf reasoner backend's parts: model directory checks and loading, decoding grammars, batching."""
