/* The reference plant, see plant.h. Hand-written from eqs. (2), (6) of the paper; the spring
 * (eq. 1 or another registered geometry) is generated/vsa2_plant_spring.h. */
#include "plant.h"

#include <math.h>

#include "vsa2_plant_spring.h"

/* vsa2_plant.geom's length. */
enum { MAX_GEOM = 4 };
typedef char plant_geom_fits[VSA2_PLANT_NGEOM <= MAX_GEOM ? 1 : -1];

enum { PLANT_OK = 0, PLANT_E_NONFINITE = -1, PLANT_E_RANGE = -2 };

/* Integrated variables: the state, input work, energy out, contact impulse. */
enum { NZ = 9 };

static int params_ok(const vsa2_plant *p)
{
    if (p == 0) return PLANT_E_RANGE;
    double pm;
    int i;
    for (i = 0; i < MAX_GEOM; ++i)
        if (!isfinite(p->geom[i])) return PLANT_E_NONFINITE;
    if (!(isfinite(p->k1) && isfinite(p->k2) && isfinite(p->B) && isfinite(p->D) &&
          isfinite(p->M) && isfinite(p->Dq) && isfinite(p->mgd) && isfinite(p->q_obs) && isfinite(p->K_obs) &&
          isfinite(p->D_obs) && isfinite(p->tau_ext)))
        return PLANT_E_NONFINITE;
    if (vsa2_plant_phi_max(p->geom, &pm, &i) != PLANT_OK) return PLANT_E_RANGE;
    if (!(p->k1 > 0.0 && p->k2 > 0.0 && p->B > 0.0 && p->D >= 0.0 && p->M > 0.0 &&
          p->Dq >= 0.0 && p->K_obs >= 0.0 && p->D_obs >= 0.0))
        return PLANT_E_RANGE;
    return PLANT_OK;
}

/* beta and its first four derivatives at phi into b (and d(beta, beta')/dgeom into dg when not
 * null); 0 inside the domain (|phi| below the static bound and a positive margin), else PLANT_E_RANGE. */
static int spring_side(const double geom[MAX_GEOM], double phi, double b[5], double *dg)
{
    double db_dg[2 * (VSA2_PLANT_NGEOM > 0 ? VSA2_PLANT_NGEOM : 1)], margin, pm;
    int i;
    vsa2_plant_k_spring(geom, &phi, b, db_dg, &margin, &pm);
    if (!(fabs(phi) < VSA2_PLANT_PHI_BOUND) || !(margin > 0.0)) return PLANT_E_RANGE;
    if (dg)
        for (i = 0; i < 2 * VSA2_PLANT_NGEOM; ++i) dg[i] = db_dg[i];
    return PLANT_OK;
}

/* beta and beta' at phi (the plant's right-hand side needs no more); return code as spring_side. */
static int beta01(const double geom[MAX_GEOM], double phi, double *b0, double *b1)
{
    double b[2], margin;
    vsa2_plant_k_spring01(geom, &phi, b, &margin);
    if (!(fabs(phi) < VSA2_PLANT_PHI_BOUND) || !(margin > 0.0)) return PLANT_E_RANGE;
    *b0 = b[0];
    *b1 = b[1];
    return PLANT_OK;
}

static double contact_torque(const vsa2_plant *p, double q, double dq, int contact_off)
{
    double delta, f;
    if (!p->obstacle || contact_off) return 0.0;
    delta = q - p->q_obs;
    if (!(delta > 0.0)) return 0.0;
    f = p->K_obs * delta + p->D_obs * dq;
    return f > 0.0 ? -f : 0.0;
}

/* Right-hand side of the state augmented with the work integrals (z[6], z[7]) and the
 * contact impulse (z[8]);
 * contact_off = 1 evaluates the free-motion side of the contact switch. */
static int rhs(const vsa2_plant *p, const double z[NZ], const double tau[2], double dz[NZ], double *tau_K,
                int contact_off)
{
    double b0, b1, T1, T2, tK;
    int rc;
    rc = beta01(p->geom, z[0] - z[2], &b0, &b1);
    if (rc) return rc;
    T1 = p->k1 * b0 * b1;
    rc = beta01(p->geom, z[1] - z[2], &b0, &b1);
    if (rc) return rc;
    T2 = p->k2 * b0 * b1;
    tK = contact_torque(p, z[2], z[5], contact_off);
    dz[0] = z[3];
    dz[1] = z[4];
    dz[2] = z[5];
    dz[3] = (tau[0] - p->D * z[3] - 2.0 * T1) / p->B;
    dz[4] = (tau[1] - p->D * z[4] - 2.0 * T2) / p->B;
    dz[5] = (2.0 * (T1 + T2) + tK + p->tau_ext - p->Dq * z[5] - p->mgd * sin(z[2])) / p->M;
    dz[6] = tau[0] * z[3] + tau[1] * z[4] + p->tau_ext * z[5];
    dz[7] = p->D * (z[3] * z[3] + z[4] * z[4]) + p->Dq * z[5] * z[5] - tK * z[5];
    dz[8] = tK;
    *tau_K = tK;
    return PLANT_OK;
}

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

int vsa2_plant_rhs(const vsa2_plant *p, const double x[6], const double tau[2], double xdot[6], double *tau_K)
{
    double z[NZ], dz[NZ], tK = 0.0;
    int i, rc;
    if (xdot == 0 || tau_K == 0) return PLANT_E_RANGE;
    for (i = 0; i < 6; ++i) xdot[i] = 0.0;
    *tau_K = 0.0;
    if (x == 0 || tau == 0) return PLANT_E_RANGE;
    rc = params_ok(p);
    if (rc) return rc;
    if (!all_finite(x, 6) || !all_finite(tau, 2)) return PLANT_E_NONFINITE;
    for (i = 0; i < 6; ++i) z[i] = x[i];
    z[6] = z[7] = z[8] = 0.0;
    rc = rhs(p, z, tau, dz, &tK, 0);
    if (rc) return rc;
    for (i = 0; i < 6; ++i) xdot[i] = dz[i];
    *tau_K = tK;
    return PLANT_OK;
}

/* One RK4 step of size h from z into zn (z and zn may not alias). */
static int rk4(const vsa2_plant *p, const double z[NZ], const double tau[2], double h, int contact_off, double zn[NZ])
{
    double zs[NZ], k1[NZ], k2[NZ], k3[NZ], k4[NZ], tK;
    int i, rc;
    if ((rc = rhs(p, z, tau, k1, &tK, contact_off)) != 0) return rc;
    for (i = 0; i < NZ; ++i) zs[i] = z[i] + 0.5 * h * k1[i];
    if ((rc = rhs(p, zs, tau, k2, &tK, contact_off)) != 0) return rc;
    for (i = 0; i < NZ; ++i) zs[i] = z[i] + 0.5 * h * k2[i];
    if ((rc = rhs(p, zs, tau, k3, &tK, contact_off)) != 0) return rc;
    for (i = 0; i < NZ; ++i) zs[i] = z[i] + h * k3[i];
    if ((rc = rhs(p, zs, tau, k4, &tK, contact_off)) != 0) return rc;
    for (i = 0; i < NZ; ++i) zn[i] = z[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return all_finite(zn, NZ) ? PLANT_OK : PLANT_E_NONFINITE;
}

/* The contact force jumps by D_obs ddelta when the link reaches the obstacle (delta = 0 with
 * ddelta > 0), which would cost RK4 its order. A substep that crosses delta = 0 is split at the
 * crossing, located by bisection on the length of a free-motion RK4 step (to 1e-14 of h).
 * (Release happens where K delta + D ddelta falls to 0: the force is continuous there.)
 * On success z has advanced by h and *t_hit is the crossing's offset in the substep (or -1). */
static int substep(const vsa2_plant *p, double z[NZ], const double tau[2], double h, double *t_hit)
{
    double zn[NZ], lo, hi, mid;
    int i, it, rc;
    *t_hit = -1.0;
    if (!(p->obstacle && z[2] <= p->q_obs)) {
        if ((rc = rk4(p, z, tau, h, 0, zn)) != 0) return rc;
    } else {
        /* Out of contact at the start: free motion unless the step reaches the obstacle. */
        if ((rc = rk4(p, z, tau, h, 1, zn)) != 0) return rc;
        if (zn[2] > p->q_obs) {
            lo = 0.0;
            hi = h;
            for (it = 0; it < 200 && hi - lo > 1e-14 * h; ++it) {
                mid = 0.5 * (lo + hi);
                if ((rc = rk4(p, z, tau, mid, 1, zn)) != 0) return rc;
                if (zn[2] > p->q_obs) hi = mid; else lo = mid;
            }
            /* Free motion up to the crossing (ending just inside), contact for the rest. */
            if ((rc = rk4(p, z, tau, hi, 1, zn)) != 0) return rc;
            *t_hit = hi;
            if (hi < h) {
                for (i = 0; i < NZ; ++i) z[i] = zn[i];
                if ((rc = rk4(p, z, tau, h - hi, 0, zn)) != 0) return rc;
            }
        }
    }
    for (i = 0; i < NZ; ++i) z[i] = zn[i];
    return PLANT_OK;
}

int vsa2_plant_advance(const vsa2_plant *p, double x[6], double w[2], const double tau[2],
                       double dt, int n_sub, double out[4])
{
    double z[NZ], dz[NZ], h, tK, peak, t_hit, first = -1.0;
    int i, s, rc;
    if (out == 0) return PLANT_E_RANGE;
    out[0] = out[1] = out[3] = 0.0;
    out[2] = -1.0;
    if (x == 0 || w == 0 || tau == 0 || n_sub < 1) return PLANT_E_RANGE;
    rc = params_ok(p);
    if (rc) return rc;
    if (!isfinite(dt) || !all_finite(x, 6) || !all_finite(w, 2) || !all_finite(tau, 2)) return PLANT_E_NONFINITE;
    if (!(dt > 0.0)) return PLANT_E_RANGE;
    h = dt / (double)n_sub;
    for (i = 0; i < 6; ++i) z[i] = x[i];
    z[6] = w[0];
    z[7] = w[1];
    z[8] = 0.0;
    if ((rc = rhs(p, z, tau, dz, &tK, 0)) != 0) return rc;
    peak = fabs(tK);
    for (s = 0; s < n_sub; ++s) {
        if ((rc = substep(p, z, tau, h, &t_hit)) != 0) return rc;
        if (t_hit >= 0.0 && first < 0.0) first = (double)s * h + t_hit;
        tK = contact_torque(p, z[2], z[5], 0);
        if (fabs(tK) > peak) peak = fabs(tK);
    }
    /* The end state must lie in the domain too (the next call would fail otherwise). */
    if ((rc = rhs(p, z, tau, dz, &tK, 0)) != 0) return rc;
    for (i = 0; i < 6; ++i) x[i] = z[i];
    w[0] = z[6];
    w[1] = z[7];
    out[0] = tK;
    out[1] = peak;
    out[2] = first;
    out[3] = z[8];
    return PLANT_OK;
}

int vsa2_plant_energy(const vsa2_plant *p, const double x[6], double *energy)
{
    double b0, b1, e;
    int rc;
    if (energy == 0) return PLANT_E_RANGE;
    *energy = 0.0;
    if (x == 0) return PLANT_E_RANGE;
    rc = params_ok(p);
    if (rc) return rc;
    if (!all_finite(x, 6)) return PLANT_E_NONFINITE;
    e = 0.5 * p->B * (x[3] * x[3] + x[4] * x[4]) + 0.5 * p->M * x[5] * x[5] + p->mgd * (1.0 - cos(x[2]));
    if ((rc = beta01(p->geom, x[0] - x[2], &b0, &b1)) != 0) return rc;
    e += p->k1 * b0 * b0;
    if ((rc = beta01(p->geom, x[1] - x[2], &b0, &b1)) != 0) return rc;
    e += p->k2 * b0 * b0;
    *energy = e;
    return PLANT_OK;
}

int vsa2_plant_phi_max(const double geom[4], double *phi_max, int *n_geom)
{
    double b[5], db_dg[2 * (VSA2_PLANT_NGEOM > 0 ? VSA2_PLANT_NGEOM : 1)], margin, pm, zero = 0.0;
    int i;
    if (phi_max == 0 || n_geom == 0) return PLANT_E_RANGE;
    *phi_max = 0.0;
    *n_geom = VSA2_PLANT_NGEOM;
    if (geom == 0) return PLANT_E_RANGE;
    for (i = 0; i < MAX_GEOM; ++i)
        if (!isfinite(geom[i])) return PLANT_E_NONFINITE;
    vsa2_plant_k_spring(geom, &zero, b, db_dg, &margin, &pm);
    /* A domain of positive width, its centre inside it. */
    if (!(pm > 0.0 && pm <= VSA2_PLANT_PHI_BOUND && margin > 0.0)) return PLANT_E_RANGE;
    *phi_max = pm;
    return PLANT_OK;
}

int vsa2_plant_springs(const double geom[4], double k, int n, const double *phi, double *out)
{
    double b[5], pm;
    int i, j, ng, rc;
    if (out == 0 || phi == 0 || n < 0) return PLANT_E_RANGE;
    for (j = 0; j < 5 * n; ++j) out[j] = 0.0;
    if ((rc = vsa2_plant_phi_max(geom, &pm, &ng)) != PLANT_OK) return rc;
    if (!isfinite(k)) return PLANT_E_NONFINITE;
    for (j = 0; j < n; ++j) {
        if (!isfinite(phi[j])) rc = PLANT_E_NONFINITE;
        else if (spring_side(geom, phi[j], b, 0) != PLANT_OK) rc = PLANT_E_RANGE;
        if (rc) break;
        out[5 * j] = b[0];
        out[5 * j + 1] = k * b[0] * b[1];
        out[5 * j + 2] = k * (b[1] * b[1] + b[0] * b[2]);
        out[5 * j + 3] = k * (3.0 * b[1] * b[2] + b[0] * b[3]);
        out[5 * j + 4] = k * (3.0 * b[2] * b[2] + 4.0 * b[1] * b[3] + b[0] * b[4]);
    }
    if (rc)
        for (i = 0; i < 5 * n; ++i) out[i] = 0.0;
    return rc;
}

int vsa2_plant_spring_dgeom(const double geom[4], int n, const double *phi, double *out)
{
    double b[5], dg[2 * (VSA2_PLANT_NGEOM > 0 ? VSA2_PLANT_NGEOM : 1)], pm;
    const int w = 1 + VSA2_PLANT_NGEOM;
    int i, j, ng, rc;
    if (out == 0 || phi == 0 || n < 0) return PLANT_E_RANGE;
    for (j = 0; j < w * n; ++j) out[j] = 0.0;
    if ((rc = vsa2_plant_phi_max(geom, &pm, &ng)) != PLANT_OK) return rc;
    for (j = 0; j < n; ++j) {
        if (!isfinite(phi[j])) rc = PLANT_E_NONFINITE;
        else if (spring_side(geom, phi[j], b, dg) != PLANT_OK) rc = PLANT_E_RANGE;
        if (rc) break;
        out[w * j] = b[0] * b[1];
        /* d(beta beta')/dg_i = beta_gi beta' + beta beta'_gi (db_dg row i: d/dg_i of beta, beta'). */
        for (i = 0; i < VSA2_PLANT_NGEOM; ++i) out[w * j + 1 + i] = dg[2 * i] * b[1] + b[0] * dg[2 * i + 1];
    }
    if (rc)
        for (i = 0; i < w * n; ++i) out[i] = 0.0;
    return rc;
}
