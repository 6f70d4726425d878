# Accuracy study of `vsa2gen identify` (docs/identify.md): IDENT_DEVICES simulated devices (default
# 200, about 4 min on 2 idle cores) that differ from the preset in every parameter, each recording the default
# excitation plan; writes results/identify-accuracy.json and prints the table of docs/identify.md.
IDENT_DEVICES ?= 200

.PHONY: identify-accuracy
identify-accuracy: $(STAMP) ## identify on IDENT_DEVICES simulated devices: accuracy and 3-sigma coverage table
	nice $(PY) -m vsa2gen.ident.accuracy $(IDENT_DEVICES) results/identify-accuracy.json 2
