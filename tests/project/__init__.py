"""Tests of the repository as a whole: layout, docs, Markdown, examples, benchmarks, bad inputs."""
