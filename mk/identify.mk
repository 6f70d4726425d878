# Accuracy study of `vsa2gen identify` (docs/identify.md): IDENT_DEVICES simulated devices (default
# 200, about 4 min on 2 idle cores) that differ from the preset in every parameter, each recording the default
# excitation plan; writes results/identify-accuracy.json and prints the table of docs/identify.md.
IDENT_DEVICES ?= 200

.PHONY: identify-accuracy
identify-accuracy: $(STAMP) ## identify on IDENT_DEVICES simulated devices: accuracy and 3-sigma coverage table
	nice $(PY) -m vsa2gen.ident.accuracy $(IDENT_DEVICES) results/identify-accuracy.json 2

# The robust law's online spring estimate against identify on the same logs (docs/identify.md, "Online
# and offline"): ONLINE_DEVICES per plan case, ONLINE_CL_DEVICES closed-loop runs (default 100 and 20, about
# 5 min on 2 busy cores); writes results/identify-online.json and prints the tables.
ONLINE_DEVICES ?= 100
ONLINE_CL_DEVICES ?= 20
.PHONY: identify-online
identify-online: $(STAMP) ## the robust law's online spring estimate against identify on the same logs: agreement table
	nice $(PY) -m vsa2gen.ident.agreement $(ONLINE_DEVICES) $(ONLINE_CL_DEVICES) results/identify-online.json 2
