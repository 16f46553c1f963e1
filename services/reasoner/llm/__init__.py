"""The OpenAI-compatible LLM client, its reply schemas, breaker and prompt templates."""
