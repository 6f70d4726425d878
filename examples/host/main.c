/*
 * A host program using the installed vsa2 CMake package (find_package(vsa2)): one tracking-law
 * call (the paper's preset, the default configuration's gains) and the runtime's default and
 * check, in the precision of the target it is linked with.
 */
#include <stdio.h>

#include "vsa2_runtime.h"

int main(void)
{
    static const vsa2_params P = VSA2_PARAMS_PAPER;
    vsa2_runtime_config def; /* the documented defaults at 10 kHz: their tracking gains kq, ks */
    const int rc_def = vsa2_runtime_config_default(&def, VSA2_R(1e-4));
    const vsa2_real x[6] = {VSA2_R(0.88), VSA2_R(-0.88), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real qd[5] = {VSA2_R(0.1), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real sd[3] = {VSA2_R(2000.0), VSA2_R(0.0), VSA2_R(0.0)};
    vsa2_real tau[2];
    int rc = vsa2_track(&P, def.kq, def.ks, x, qd, sd, tau);
    /* A configuration the runtime must refuse (all zeros): the runtime is linked and checks. */
    const vsa2_runtime_config cfg = {0};
    int field = 0, rc_cfg = vsa2_runtime_config_check(&cfg, &field);

    printf("vsa2 %s %s: vsa2_track rc %d tau %.17g %.17g; empty config rc %d field %d; default config rc %d\n",
           VSA2_VERSION, sizeof(vsa2_real) == sizeof(float) ? "float" : "double", rc, (double)tau[0], (double)tau[1],
           rc_cfg, field, rc_def);
    return rc == VSA2_OK && rc_cfg != VSA2_OK && rc_def == VSA2_OK ? 0 : 1;
}
