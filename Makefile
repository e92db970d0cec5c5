# The two commands of the README. Both set up .venv from the project's own files first.
.PHONY: reproduce test full

reproduce:
	bash .ci/setup
	.venv/bin/goeformal reproduce --quick --out results --jobs 2

full:
	bash .ci/setup
	.venv/bin/goeformal reproduce --out results --jobs 2

test:
	bash .ci/run
