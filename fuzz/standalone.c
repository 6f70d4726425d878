/*
 * Driver for fuzz targets without libFuzzer (gcc sanitizer builds, machines without
 * libclang-rt): `standalone FILE...` runs each file through LLVMFuzzerTestOneInput;
 * `standalone -random N [SEED]` runs N pseudo-random inputs of up to 512 bytes (fixed sequence).
 * A failed check aborts (non-zero exit), as under libFuzzer.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int run_file(const char *path)
{
    static uint8_t buf[1 << 16];
    size_t n;
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "standalone: cannot open %s\n", path);
        return 1;
    }
    n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    (void)LLVMFuzzerTestOneInput(buf, n);
    return 0;
}

int main(int argc, char **argv)
{
    int i, bad = 0;
    if (argc >= 3 && strcmp(argv[1], "-random") == 0) {
        const long count = strtol(argv[2], NULL, 10);
        uint64_t s = argc >= 4 ? strtoull(argv[3], NULL, 10) : 20091011u;
        long k;
        for (k = 0; k < count; ++k) {
            uint8_t buf[512];
            size_t n, j;
            s = s * 6364136223846793005u + 1442695040888963407u;
            n = (size_t)(s >> 33) % sizeof buf;
            for (j = 0; j < n; ++j) {
                s = s * 6364136223846793005u + 1442695040888963407u;
                buf[j] = (uint8_t)(s >> 56);
            }
            /* Half of the inputs keep small opcodes rare, so most values are near nominal. */
            if (k % 2 == 0) {
                for (j = 2; j < n; ++j) {
                    buf[j] = (uint8_t)(buf[j] | 0x20u);
                }
            }
            (void)LLVMFuzzerTestOneInput(buf, n);
        }
        printf("standalone: %ld random inputs passed\n", count);
        return 0;
    }
    for (i = 1; i < argc; ++i) {
        bad |= run_file(argv[i]);
    }
    printf("standalone: %d inputs passed\n", argc - 1 - bad);
    return bad;
}
