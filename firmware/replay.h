/*
 * Trajectory replay of the vsa2 firmware runtime: feeds recorded measurements to vsa2_step and
 * records what it returns. The same code runs on the Cortex-M targets (main_cm.c, semihosting
 * file I/O under QEMU) and on the host (main_host.c, stdio; also run under callgrind), so their
 * outputs compare bit for bit up to the libm in use. Test firmware, not part of the library.
 *
 * Files are little-endian; "real" is vsa2_real of the build (4 or 8 bytes), stored raw.
 *
 * Input ("VSA2RIN4"):
 *   char magic[8]; uint32 real_bytes; uint32 n_steps; uint32 n_commands; uint32 zero;
 *   real cfg[VSA2_FW_CFG_N]   the elements of vsa2_runtime_config in declaration order, arrays and
 *                             the params/ref structs expanded (VSA2_RUNTIME_CONFIG_ELEMENTS of the
 *                             generated vsa2_runtime_config.h; firmware/fwtools.py writes the same
 *                             order from vsa2gen/runtime_spec.py), int fields (reaction_enabled,
 *                             law: VSA2_LAW_*, reference: VSA2_REF_*) as reals;
 *   real x0[6];               state passed to vsa2_runtime_init;
 *   real rec[n_steps][8];     per step: the recorded measurement x[6] and the torques tau[2] the
 *                             recording's controller returned for it;
 *   real cmd[n_commands][4];  the host's commands (reference = VSA2_REF_COMMAND; 0 of them for the
 *                             profile): step k (given between steps k - 1 and k), q, dq, sigma, by
 *                             non-decreasing k; given with vsa2_runtime_command after the step's
 *                             vsa2_step_applied, refused ones included (their code is recorded).
 *
 * Commanded runs also check the reference generator alone: the replay keeps a copy of the runtime's
 * plan taken after init, gives it the commands the runtime accepted (vsa2_plan_command at the same
 * step) and, before each free-motion step, evaluates it with vsa2_plan_eval at the step's index from
 * its own call site (vsa2_fw_plan_eval). The copy's reference must be bit-identical to the runtime's
 * after the step; it also tells whether the reference is moving and whether the step plans a stop,
 * which classify the generator's instruction counts (firmware/report.py counts them at vsa2_step's
 * own call of the generator, or at vsa2_fw_plan_eval where a compiler inlined that).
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
 *   then per step: real tau[2], r, r_filtered, tau_J; int32 rc, mode_before, mode_after, faults,
 *   cmd_rc, gen. mode_before (the runtime's mode when the step was called) classifies the step as
 *   free motion (VSA2_MODE_TRACK) or reaction (VSA2_MODE_REACT) for instruction counting. cmd_rc:
 *   the code of the last command given before this step, VSA2_FW_NO_COMMAND if none was. gen (commanded
 *   runs): bit 0 the generator copy was evaluated before this step, bit 1 its reference was moving
 *   there (a derivative of q_d or sigma_d not zero), bit 2 it differed from the runtime's (a defect),
 *   bit 3 the evaluation planned a stop (the watchdog's or a streamed path's at the edge of q_range:
 *   a planning inside the step, as a command's).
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
#define VSA2_FW_IN_COMMAND 4
#define VSA2_FW_IN_HEADER 24
#define VSA2_FW_OUT_HEADER 32
#define VSA2_FW_OUT_RECORD (5 * sizeof(vsa2_real) + 6 * 4)
#define VSA2_FW_NO_COMMAND 1
enum { VSA2_FW_GEN_EVALUATED = 1, VSA2_FW_GEN_MOVING = 2, VSA2_FW_GEN_MISMATCH = 4, VSA2_FW_GEN_STOP = 8 };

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

/* The call site of the evaluation of the plan's copy (commanded runs, above); *rc its code. */
void vsa2_fw_plan_eval(vsa2_plan *p, uint64_t k, vsa2_real qd[5], vsa2_real sd[3], int *rc) __attribute__((noinline));

#endif /* VSA2_FW_REPLAY_H */
