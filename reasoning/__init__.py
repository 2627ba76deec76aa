"""Reasoning: diagnosis and prognosis on SampleBlock streams; imports only drivers.streams."""
