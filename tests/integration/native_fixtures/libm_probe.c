/* libm_probe.c: the C library functions the native models compute with, on fixed
 * arguments, for the test that compares the win64 binaries (mingw-w64: msvcrt and
 * libmingwex) with the linux64 ones (glibc) and names the functions that differ.
 *
 *   libm_probe OUT
 *
 * prints the function names, one a line, and writes to OUT, for each function in that
 * order, N_ARGS results (doubles, the machine's byte order). The arguments come from
 * integer arithmetic and exact scaling, so they are the same bits on every platform.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define N_ARGS 20000

static unsigned long long rng_state = 0x9E3779B97F4A7C15ull;

/* xorshift64*: a uniform double in [lo, hi) from 53 random bits */
static double uniform(double lo, double hi) {
    unsigned long long x;
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    x = rng_state * 0x2545F4914F6CDD1Dull;
    return lo + (hi - lo) * ((double)(x >> 11) * (1.0 / 9007199254740992.0));
}

/* "<17 digits>e<exponent>" from integers, without the C library's number formatting */
static void decimal_text(char *buf, unsigned long long mantissa, int exponent) {
    char digits[32];
    int n = 0, pos = 0;
    do { digits[n++] = (char)('0' + (int)(mantissa % 10)); mantissa /= 10; } while (mantissa);
    while (n > 0) buf[pos++] = digits[--n];
    buf[pos++] = 'e';
    if (exponent < 0) { buf[pos++] = '-'; exponent = -exponent; }
    n = 0;
    do { digits[n++] = (char)('0' + exponent % 10); exponent /= 10; } while (exponent);
    while (n > 0) buf[pos++] = digits[--n];
    buf[pos] = '\0';
}

int main(int argc, char **argv) {
    static double out[N_ARGS];
    static const char *const names[] = {"exp", "log2", "pow", "tan", "tanh", "ldexp",
                                        "floor", "ceil", "strtod"};
    size_t f, k;
    FILE *file;
    if (argc != 2) { fprintf(stderr, "usage: libm_probe OUT\n"); return 2; }
    file = fopen(argv[1], "wb");
    if (file == NULL) { fprintf(stderr, "cannot write %s\n", argv[1]); return 1; }
    for (f = 0; f < sizeof names / sizeof names[0]; f++) {
        for (k = 0; k < N_ARGS; k++) {
            double x = uniform(-1.0, 1.0), y = uniform(-1.0, 1.0);
            switch (f) {
            case 0: out[k] = exp(40.0 * x - 10.0); break;              /* [-50, 30) */
            case 1: out[k] = log2(ldexp(1.0 + fabs(x), (int)(30.0 * y))); break;
            case 2: out[k] = pow(5.0 * (x + 1.0) + 1e-3, 3.0 * y); break;
            case 3: out[k] = tan(1.55 * x); break;
            case 4: out[k] = tanh(20.0 * x); break;
            case 5: out[k] = ldexp(x, (int)(60.0 * y)); break;
            case 6: out[k] = floor(1e4 * x); break;
            case 7: out[k] = ceil(1e4 * x); break;
            default: {
                char text[48];
                unsigned long long m = 10000000000000000ull +
                    (unsigned long long)((x + 1.0) * 4.4e16);
                decimal_text(text, m, (int)(25.0 * y) - 16);
                out[k] = strtod(text, NULL);
            }
            }
        }
        if (fwrite(out, sizeof out[0], N_ARGS, file) != N_ARGS) return 1;
        printf("%s\n", names[f]);
    }
    return fclose(file) == 0 ? 0 : 1;
}
