# Plain-Make fragment for firmware projects without CMake: sources, include path and flags of the
# vsa2 C library (generated code + firmware runtime). In your Makefile:
#
#   VSA2_DIR       := path/to/vsa2gen     # this folder
#   VSA2_PRECISION := f32                 # f32 (float, VSA2_SINGLE_PRECISION) or f64 (double)
#   include $(VSA2_DIR)/vsa2.mk
#   SRCS     += $(VSA2_SRC)               # generated/*.c and c_runtime/vsa2_runtime.c (which
#                                         # includes its parts c_runtime/rt_*.c, vsa2_plan.c:
#                                         # never compile those alone)
#   CPPFLAGS += $(VSA2_CPPFLAGS)          # -I... and the precision's define
#   LDLIBS   += $(VSA2_LDLIBS)            # -lm
#   CFLAGS   += $(VSA2_STRICT_CFLAGS)     # optional: the strict warning set as errors
#   VSA2_LAWS := paper                    # optional, before the include: the runtime's laws
#                                         # (default "paper robust"); one law lets the linker
#                                         # drop the other's code (docs/integration.md)
#
# Every source that includes vsa2.h must see the same VSA2_CPPFLAGS as the library: the link
# names carry the precision, so a mismatch fails to link. Never add -ffast-math (vsa2.h stops it).
VSA2_DIR       ?= $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
VSA2_PRECISION ?= f32

VSA2_LAWS      ?= paper robust

ifeq ($(filter f32 f64,$(VSA2_PRECISION)),)
$(error VSA2_PRECISION = $(VSA2_PRECISION) is invalid: must be f32 or f64)
endif
ifneq ($(filter-out paper robust,$(VSA2_LAWS))$(if $(strip $(VSA2_LAWS)),,none),)
$(error VSA2_LAWS = $(VSA2_LAWS) is invalid: must be paper, robust or both)
endif

VSA2_GENERATED_SRC := $(sort $(wildcard $(VSA2_DIR)/generated/*.c))
VSA2_RUNTIME_SRC   := $(VSA2_DIR)/c_runtime/vsa2_runtime.c
VSA2_SRC           := $(VSA2_GENERATED_SRC) $(VSA2_RUNTIME_SRC)
VSA2_CPPFLAGS      := -I$(VSA2_DIR)/generated -I$(VSA2_DIR)/c_runtime \
                      $(if $(filter f32,$(VSA2_PRECISION)),-DVSA2_SINGLE_PRECISION) \
                      $(if $(filter paper,$(VSA2_LAWS)),,-DVSA2_RUNTIME_NO_PAPER_LAW) \
                      $(if $(filter robust,$(VSA2_LAWS)),,-DVSA2_RUNTIME_NO_ROBUST_LAW)
VSA2_LDLIBS        := -lm
# vsa2gen.compiled.STRICT_CFLAGS (a test keeps the two equal).
VSA2_STRICT_CFLAGS := -std=c99 -Wall -Wextra -Wpedantic -Werror -Wshadow -Wmissing-prototypes \
                      -Wdouble-promotion -Wfloat-conversion
