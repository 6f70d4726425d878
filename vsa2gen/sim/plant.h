/*
 * The reference plant: model (6) of the 1-dof VSA-II arm with a fixed compliant obstacle,
 * integrated with fixed-step classical Runge-Kutta (RK4), for the simulation, the campaign, the
 * tests, the examples and the fuzz tests. Model (6) is hand-written here from the paper; the
 * spring of one side is the registered geometry's beta(phi) differentiated by CasADi
 * (generated/vsa2_plant_spring.h, vsa2gen/sim/plant_spring.py), never the controller's kernels.
 *
 * Always double precision (the plant is the continuous-time "truth"; the controller's
 * precision is chosen separately). Units are the caller's, consistent (paper: N mm,
 * kg m mm, s, rad). State x = {theta1, theta2, q, dtheta1, dtheta2, dq}; phi_i = theta_i - q.
 *
 *   B ddtheta_i + D dtheta_i + 2 T_i(phi_i) = tau_i,      T_i = k_i beta beta'   (eq. 2)
 *   M ddq + Dq dq + mgd sin q = 2 (T_1 + T_2) + tau_K + tau_ext                   (eq. 6)
 *
 * Contact (when obstacle != 0): penetration delta = q - q_obs (the obstacle blocks motion
 * towards larger q). For delta > 0 the obstacle pushes back with the Kelvin-Voigt force
 * tau_K = -(K_obs delta + D_obs ddelta), clamped so it never pulls (tau_K <= 0); else tau_K = 0.
 *
 * Return codes: 0 ok; -1 a non-finite input or result; -2 invalid parameter, null pointer,
 * n_sub < 1, dt <= 0, or a deflection outside the geometry's domain |phi_i| < phi_max (the model's
 * domain). On error the state is left unchanged and outputs are zeroed.
 */
#ifndef VSA2_SIM_PLANT_H
#define VSA2_SIM_PLANT_H

/* vsa2gen:api-begin (cffi declarations; keep free of macros) */
typedef struct {
    double geom[4];  /* the geometry's parameters in its order (four-bar: R/L [1], > 1), unused ones 0 */
    double k1;       /* spring stiffness of side 1 [torque/rad], > 0 */
    double k2;       /* spring stiffness of side 2 [torque/rad], > 0 */
    double B;        /* motor inertia (each motor) [inertia], > 0 */
    double D;        /* motor viscous friction [torque s/rad], >= 0 */
    double M;        /* link inertia [inertia], > 0 */
    double Dq;       /* link viscous friction [torque s/rad], >= 0 */
    double mgd;      /* gravity torque amplitude [torque] */
    double q_obs;    /* obstacle surface position [rad] */
    double K_obs;    /* obstacle stiffness [torque/rad], >= 0 */
    double D_obs;    /* obstacle damping [torque s/rad], >= 0 */
    int obstacle;    /* 0: free motion, 1: obstacle present */
    double tau_ext;  /* external torque on the link [torque] (a push), held; 0 by default */
} vsa2_plant;

/* xdot = f(x, tau); *tau_K = contact torque at x. */
int vsa2_plant_rhs(const vsa2_plant *p, const double x[6], const double tau[2], double xdot[6], double *tau_K);

/* Advance x over dt with tau held constant (zero-order hold), n_sub RK4 steps of dt/n_sub;
 * a substep in which the link reaches the obstacle is split at that instant (the contact force
 * jumps there by D_obs ddelta). w = {input work int (tau.dtheta + tau_ext dq) dt, energy out
 * int (D |dtheta|^2 + Dq dq^2 - tau_K dq) dt} is accumulated (integrated with the state).
 * out = {tau_K at the end, max |tau_K| over the substep points, time of the first contact
 * onset after the start of this call [s] or -1 if none, contact impulse int tau_K dt over
 * the call [torque s]}. */
int vsa2_plant_advance(const vsa2_plant *p, double x[6], double w[2], const double tau[2],
                       double dt, int n_sub, double out[4]);

/* One side's spring at n deflections phi[j] [rad] for spring constant k: out[5 j + i] = (beta, T,
 * sigma, sigma', sigma'')_i (T = k beta beta', sigma = dT/dphi). geom as in vsa2_plant. */
int vsa2_plant_springs(const double geom[4], double k, int n, const double *phi, double *out);

/* Per unit spring constant, f = beta beta' (T = k f) and its derivatives in the geometry's
 * parameters: out[(1 + VSA2_PLANT_NGEOM) j] = f(phi[j]), then df/dgeom_i. */
int vsa2_plant_spring_dgeom(const double geom[4], int n, const double *phi, double *out);

/* The domain's half-width phi_max(geom) [rad] and the number of geometry parameters. */
int vsa2_plant_phi_max(const double geom[4], double *phi_max, int *n_geom);

/* Mechanical energy: kinetic + spring potential 2 (k1 beta1^2 + k2 beta2^2)/2 + mgd (1 - cos q)
 * (the obstacle is outside the system; its work is in w[1]). */
int vsa2_plant_energy(const vsa2_plant *p, const double x[6], double *energy);
/* vsa2gen:api-end */

#endif /* VSA2_SIM_PLANT_H */
