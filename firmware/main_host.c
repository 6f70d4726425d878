/*
 * Host build of the replay (replay.h): `replay IN OUT`. Same replay code as the Cortex-M
 * firmware, so its output is the reference the QEMU runs are compared with, and its
 * instruction counts (valgrind --tool=callgrind) the host column of the report.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "replay.h"

static unsigned char *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf = NULL;
    long n;
    if (!f) {
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) > 0 && fseek(f, 0, SEEK_SET) == 0) {
        buf = malloc((size_t)n);
        if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
            free(buf);
            buf = NULL;
        }
        *len = (size_t)n;
    }
    fclose(f);
    return buf;
}

int main(int argc, char **argv)
{
    unsigned char *in, *out;
    size_t in_len = 0, out_len;
    vsa2_runtime rt;
    FILE *f;
    int rc;
    if (argc != 3) {
        fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
        return 2;
    }
    in = read_file(argv[1], &in_len);
    if (!in) {
        fprintf(stderr, "replay: cannot read %s\n", argv[1]);
        return 2;
    }
    out_len = vsa2_fw_out_size(vsa2_fw_in_steps(in, in_len));
    out = malloc(out_len);
    if (!out) {
        free(in);
        return 4;
    }
    memset(&rt, 0, sizeof rt);
    rc = vsa2_fw_replay(&rt, in, in_len, out, out_len);
    free(in);
    if (rc != VSA2_FW_OK) {
        fprintf(stderr, "replay: malformed input %s\n", argv[1]);
        free(out);
        return 3;
    }
    f = fopen(argv[2], "wb");
    rc = (f && fwrite(out, 1, out_len, f) == out_len) ? 0 : 2;
    if (f && fclose(f) != 0) {
        rc = 2;
    }
    free(out);
    if (rc != 0) {
        fprintf(stderr, "replay: cannot write %s\n", argv[2]);
    }
    return rc;
}
