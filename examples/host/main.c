/*
 * A host program using the installed vsa2 CMake package (find_package(vsa2)): one tracking-law
 * call and one runtime step in the precision of the target it is linked with.
 */
#include <stdio.h>

#include "vsa2_runtime.h"

int main(void)
{
    static const vsa2_params P = VSA2_PARAMS_DEFAULT; /* or generate --params FILE.toml */
    static const vsa2_real KQ[4] = {VSA2_R(360000.0), VSA2_R(60000.0), VSA2_R(3700.0), VSA2_R(100.0)};
    static const vsa2_real KS[2] = {VSA2_R(900.0), VSA2_R(60.0)};
    const vsa2_real x[6] = {VSA2_R(0.88), VSA2_R(-0.88), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real qd[5] = {VSA2_R(0.1), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real sd[3] = {VSA2_R(2000.0), VSA2_R(0.0), VSA2_R(0.0)};
    vsa2_real tau[2];
    int rc = vsa2_track(&P, KQ, KS, x, qd, sd, tau);
    /* A configuration the runtime must refuse (all zeros): the runtime is linked and checks. */
    const vsa2_runtime_config cfg = {0};
    int field = 0, rc_cfg = vsa2_runtime_config_check(&cfg, &field);

    printf("vsa2 %s %s: vsa2_track rc %d tau %.17g %.17g; empty config rc %d field %d\n", VSA2_VERSION,
           sizeof(vsa2_real) == sizeof(float) ? "float" : "double", rc, (double)tau[0], (double)tau[1], rc_cfg,
           field);
    return rc == VSA2_OK && rc_cfg != VSA2_OK ? 0 : 1;
}
