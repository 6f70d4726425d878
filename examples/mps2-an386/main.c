/*
 * Example firmware: the VSA-II controller on a Cortex-M4F (float), run under QEMU (mps2-an386).
 *
 * The control loop calls vsa2_step() at 10 kHz for the paper's 5 s rest-to-rest motion (90 degrees
 * while the stiffness reference dips from 3000 to 2000 N mm/rad at peak speed). On a real board
 * read_encoders() and write_motor_torques() talk to the hardware; here they are a simulation of
 * the actuator, the repository's reference plant (vsa2gen/sim/plant.c: model (6) of the paper in
 * double precision, RK4, torques held over each period), which shares no code with the library,
 * so the loop is closed around an independent plant.
 * Prints the state every 0.5 s and the tracking errors at the end over semihosting; the exit
 * status is 0 when every step returned VSA2_OK.
 *
 * Build and run: see README.md next to this file.
 */
#include <math.h>

#include "plant.h"
#include "semihost.h"
#include "vsa2_runtime.h"

#ifdef VSA2_SINGLE_PRECISION
#define EX_FABS fabsf
#else
#define EX_FABS fabs
#endif

#define EX_RATE_HZ 10000L
#define EX_STEPS (5L * EX_RATE_HZ)   /* 5 s */
#define EX_PRINT_EVERY (EX_RATE_HZ / 2)
#define EX_SUBSTEPS 1                /* plant integration steps per control period */
#define EX_DT VSA2_R(1e-4)           /* control period [s]: 1 / EX_RATE_HZ */

/* ---- the simulated actuator (stands in for the encoders and motor drivers of a board) ---- */

static double plant_x[6]; /* theta1, theta2, q [rad], rates [rad/s] */
/* The actuator's data: the paper's (N mm, kg m mm, s), vsa2gen.params.PAPER. */
static const vsa2_params PLANT = VSA2_PARAMS_PAPER;

/* The reference plant (vsa2gen/sim/plant.h) with the actuator's data, set up in main(). */
static vsa2_plant plant;

/* One control period with the torques held (zero-order hold), EX_SUBSTEPS RK4 steps. */
static int plant_step(const vsa2_real tau[2])
{
    double w[2] = {0.0, 0.0}, out[4];
    const double u[2] = {(double)tau[0], (double)tau[1]};
    return vsa2_plant_advance(&plant, plant_x, w, u, (double)EX_DT, EX_SUBSTEPS, out);
}

/* Device stiffness 2 (sigma_1(phi1) + sigma_2(phi2)) of the simulated actuator [N mm/rad], by the
 * library's vsa2_spring (for the printout). */
static vsa2_real plant_stiffness(const vsa2_params *p)
{
    vsa2_real s1[5], s2[5];
    if (vsa2_spring(p, 1, (vsa2_real)(plant_x[0] - plant_x[2]), s1) != VSA2_OK ||
        vsa2_spring(p, 2, (vsa2_real)(plant_x[1] - plant_x[2]), s2) != VSA2_OK) {
        return VSA2_R(0.0);
    }
    return VSA2_R(2.0) * (s1[2] + s2[2]);
}

/* Symmetric preload phi1 = -phi2 = phi with device stiffness 2 (sigma_1 + sigma_2)(phi) = sigma
 * (at rest for even springs; bisection: sigma is increasing in |phi| on (0, phi_max)). */
static vsa2_real preload_for(const vsa2_params *p, vsa2_real sigma)
{
    vsa2_real lo = VSA2_R(0.0), hi = VSA2_R(1.2), s1[5], s2[5];
    int i;
    for (i = 0; i < 40; ++i) {
        const vsa2_real mid = VSA2_R(0.5) * (lo + hi);
        if (vsa2_spring(p, 1, mid, s1) == VSA2_OK && vsa2_spring(p, 2, mid, s2) == VSA2_OK &&
            VSA2_R(2.0) * (s1[2] + s2[2]) < sigma) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return VSA2_R(0.5) * (lo + hi);
}

static void read_encoders(vsa2_real x[6])
{
    int i;
    for (i = 0; i < 6; ++i) {
        x[i] = (vsa2_real)plant_x[i];
    }
}

static int write_motor_torques(const vsa2_real tau[2])
{
    return plant_step(tau);
}

/* ---- printing over semihosting (no printf: the library and this image need no stdio) ---- */

static void put(const char *s)
{
    vsa2_sh_write0(s);
}

/* v with `decimals` digits after the point (|v| < 2e9 / 10^decimals). */
static void put_real(vsa2_real v, int decimals)
{
    char buf[32], digits[24];
    long scale = 1, iv;
    int n = 0, k = 0, i;
    for (i = 0; i < decimals; ++i) {
        scale *= 10;
    }
    if (v < VSA2_R(0.0)) {
        buf[n++] = '-';
        v = -v;
    }
    iv = (long)(v * (vsa2_real)scale + VSA2_R(0.5));
    do {
        digits[k++] = (char)('0' + iv % 10);
        iv /= 10;
    } while (iv > 0 || k <= decimals);
    while (k > 0) {
        if (k == decimals) {
            buf[n++] = '.';
        }
        buf[n++] = digits[--k];
    }
    buf[n] = '\0';
    put(buf);
}

static void put_int(long v)
{
    put_real((vsa2_real)v, 0);
}

int main(void)
{
    static vsa2_runtime rt; /* 284 B of controller state */
    vsa2_runtime_config cfg;
    const vsa2_params *p = &PLANT;
    vsa2_real phi0, x[6], tau[2], e_q = VSA2_R(0.0), e_s = VSA2_R(0.0);
    vsa2_telemetry tm;
    long k, bad = 0;
    int rc;

    /* The documented defaults (vsa2gen/runtime_spec.py, those of vsa2gen.runtime.RuntimeConfig):
     * the paper's data and reference, tracking and reaction poles -20, -20, -30, -30 / -30, -30
     * and -110, -87, -23, the paper's law; at 10 kHz. */
    rc = vsa2_runtime_config_default(&cfg, EX_DT);
    if (rc != VSA2_OK) {
        put("vsa2_runtime_config_default failed\n");
        return 1;
    }
    plant.geom[0] = (double)p->r_over_l; /* the four-bar's one parameter */
    plant.k1 = (double)p->k1;
    plant.k2 = (double)p->k2;
    plant.B = (double)p->B;
    plant.D = (double)p->D;
    plant.M = (double)p->M;
    plant.Dq = (double)p->Dq;
    plant.mgd = (double)p->mgd; /* no obstacle, no push: those fields stay 0 */
    phi0 = preload_for(p, cfg.ref.sigma_init);
    plant_x[0] = (double)phi0; /* at rest at q = 0, preloaded to the reference's sigma_init */
    plant_x[1] = -(double)phi0;
    put("vsa2 example firmware " VSA2_VERSION
#ifdef VSA2_SINGLE_PRECISION
        ", float"
#else
        ", double"
#endif
        ": vsa2_step at ");
    put_int(EX_RATE_HZ);
    put(" Hz, ");
    put_int(EX_STEPS);
    put(" steps\n");

    read_encoders(x);
    rc = vsa2_runtime_init(&rt, &cfg, x);
    if (rc != VSA2_OK) {
        put("vsa2_runtime_init failed\n");
        return 1;
    }
    for (k = 0; k < EX_STEPS; ++k) {
        read_encoders(x);
        rc = vsa2_step(&rt, x, tau); /* always finite torques; {0, 0} after a latched fault */
        bad += rc != VSA2_OK;
        (void)vsa2_runtime_telemetry(&rt, &tm); /* t, references, mode of this step */
        if (EX_FABS(x[2] - tm.qd[0]) > e_q) {
            e_q = EX_FABS(x[2] - tm.qd[0]);
        }
        if (EX_FABS(plant_stiffness(p) - tm.sd[0]) > e_s) {
            e_s = EX_FABS(plant_stiffness(p) - tm.sd[0]);
        }
        if ((k + 1) % EX_PRINT_EVERY == 0) {
            put("t ");
            put_real(tm.t, 4);
            put(" s: q ");
            put_real((vsa2_real)plant_x[2], 5);
            put(" rad (q_d ");
            put_real(tm.qd[0], 5);
            put("), sigma ");
            put_real(plant_stiffness(p), 1);
            put(" N mm/rad (sigma_d ");
            put_real(tm.sd[0], 1);
            put("), tau ");
            put_real(tau[0], 2);
            put(" ");
            put_real(tau[1], 2);
            put(" N mm, mode ");
            put_int(tm.mode);
            put("\n");
        }
        if (write_motor_torques(tau) != 0) {
            put("the plant left its domain\n");
            return 3;
        }
    }
    put("max |q - q_d| ");
    put_real(e_q, 6);
    put(" rad, max |sigma - sigma_d| ");
    put_real(e_s, 3);
    put(" N mm/rad, steps not OK ");
    put_int(bad);
    put(", faults ");
    put_int((long)tm.faults);
    put("\n");
    return bad == 0 ? 0 : 2;
}
