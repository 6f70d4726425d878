# Mutation testing (tools/mutate.py, docs/mutation.md): each mutant of c_runtime/ or the laws' glue
# against its chosen tests, in a scratch copy of the checkout; results/mutate.json; fails on a survivor
# that docs/mutation.md does not explain. About 10-15 min.
.PHONY: mutate
mutate: $(STAMP) ## mutation testing of the runtime and the laws' glue; results/mutate.json, fails on an unexplained survivor
	nice $(PY) tools/mutate.py --out results/mutate.json
