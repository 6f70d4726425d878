/*
 * Trajectory replay of the vsa2 firmware runtime: feeds recorded measurements to vsa2_step and
 * records what it returns. The same code runs on the Cortex-M targets (main_cm.c, semihosting
 * file I/O under QEMU) and on the host (main_host.c, stdio; also run under callgrind), so their
 * outputs compare bit for bit up to the libm in use. Test firmware, not part of the library.
 *
 * Files are little-endian; "real" is vsa2_real of the build (4 or 8 bytes), stored raw.
 *
 * Input ("VSA2RIN3"):
 *   char magic[8]; uint32 real_bytes; uint32 n_steps;
 *   real cfg[VSA2_FW_CFG_N]   the elements of vsa2_runtime_config in declaration order, arrays and
 *                             the params/ref structs expanded (VSA2_RUNTIME_CONFIG_ELEMENTS of the
 *                             generated vsa2_runtime_config.h; firmware/fwtools.py writes the same
 *                             order from vsa2gen/runtime_spec.py), int fields (reaction_enabled,
 *                             law: VSA2_LAW_*) as reals;
 *   real x0[6];               state passed to vsa2_runtime_init;
 *   real rec[n_steps][8];     per step: the recorded measurement x[6] and the torques tau[2] the
 *                             recording's controller returned for it.
 *
 * Replay with the recorded applied torques: the recorded states do not respond to the torques of
 * the replayed controller, so its observer (15) must be told the torques that really acted on
 * the recorded plant. Before step k > 0 the replay reports the recorded tau[k-1] as the torques
 * applied over the last period (vsa2_step_applied, which the observer integrates). Without that, every
 * torque difference would come back through the residual r, which feeds the torques with the
 * gain kR in reaction (17) and B/M through the deflection guard: about 13x per step with the
 * paper's kR = 2e5, so two libm implementations would disagree completely after a few dozen
 * steps, a property of open-loop replay, not of the controller (in the closed loop the plant's
 * momentum absorbs the difference). Where the replayed torques equal the recorded ones this
 * report changes nothing, and the replay reproduces the recording bit for bit.
 *
 * Output ("VSA2ROUT"):
 *   char magic[8]; uint32 real_bytes; uint32 n_steps; int32 init_rc; uint32 runtime_bytes
 *   (sizeof(vsa2_runtime)); uint32 max_stack_bytes (deepest stack below the call of vsa2_step
 *   over all steps, 0 where not measured: host); uint32 zero;
 *   then per step: real tau[2], r, r_filtered, tau_J; int32 rc, mode_before, mode_after, faults.
 *   mode_before (the runtime's mode when the step was called) classifies the step as free
 *   motion (VSA2_MODE_TRACK) or reaction (VSA2_MODE_REACT) for instruction counting.
 */
#ifndef VSA2_FW_REPLAY_H
#define VSA2_FW_REPLAY_H

#include <stddef.h>
#include <stdint.h>

#include "vsa2_runtime.h"

/* The number of config elements (one per element of the generated list). */
#define VSA2_FW_COUNT_ONE(m, id, law) +1
#define VSA2_FW_CFG_N (0 VSA2_RUNTIME_CONFIG_ELEMENTS(VSA2_FW_COUNT_ONE, VSA2_FW_COUNT_ONE))
#define VSA2_FW_IN_RECORD 8
#define VSA2_FW_IN_HEADER 16
#define VSA2_FW_OUT_HEADER 32
#define VSA2_FW_OUT_RECORD (5 * sizeof(vsa2_real) + 4 * 4)

/* Errors of vsa2_fw_replay (the runtime's own codes go into the output file). */
enum { VSA2_FW_OK = 0, VSA2_FW_E_FORMAT = 1, VSA2_FW_E_SPACE = 2 };

/* Bytes of output for an input of n_steps steps. */
size_t vsa2_fw_out_size(size_t n_steps);

/* Number of steps in the input, after checking its header and length; 0 if malformed. */
size_t vsa2_fw_in_steps(const unsigned char *in, size_t in_len);

/* Replays `in` into `out` (capacity out_cap). Returns VSA2_FW_OK or VSA2_FW_E_*. */
int vsa2_fw_replay(vsa2_runtime *rt, const unsigned char *in, size_t in_len, unsigned char *out, size_t out_cap);

/* The two call sites of vsa2_step, one per mode, so that instruction counters can tell free-motion
 * from reaction steps: firmware/report.py finds the call instruction in each and counts from it to
 * the instruction after it (QEMU plugin), or takes the inclusive cost of vsa2_step called from
 * each (callgrind). Not inlined, and built with -fno-ipa-icf so the compiler keeps them apart. On ARM they also
 * measure the stack the call uses and raise *stack to it. */
void vsa2_fw_step_free(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real tau[2], int *rc, uint32_t *stack)
    __attribute__((noinline));
void vsa2_fw_step_react(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real tau[2], int *rc, uint32_t *stack)
    __attribute__((noinline));

#endif /* VSA2_FW_REPLAY_H */
