"""Program synthesis: text-to-SQL models, decoding, and the safe executor."""
