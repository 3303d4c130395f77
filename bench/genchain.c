/* Writes the benchmark chain of ../shared/bench/chain.md ("lumped transmission line", N stages)
 * as libbond XML, for any N:
 *
 *   build/bench/genchain N FILE      (FILE "-" is stdout)
 *
 * The element names, bond orientations, parameters and initial values are the spec's: Se, J1_k,
 * I_k (state p_k), R_k, J0_k, C_k (state q_k), RL; L, R, C, RL, E; p_k(0) = 0 (the default
 * init, so not written) and q_k(0) = 0.1 (k mod 10), written as the decimal "0.3", which is what
 * (k mod 10)/10.0 rounds to in the hand-written program (bench/chain.c), so both start from the
 * same doubles.
 *
 * At N = 10^6 the file holds ~10^7 objects, so it is compact: short bond ids (s, i_k, r_k, j_k,
 * c_k, n_k, l), no indentation, and one object per line so that a diagnostic's file:line still
 * names one object. Stdio does the buffering; nothing is held in memory.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The stage's objects, in the order of the spec's table and bond list. */
static void write_stage(FILE *out, long k, long n)
{
    static const char *const init[10] = {"0",   "0.1", "0.2", "0.3", "0.4",
                                         "0.5", "0.6", "0.7", "0.8", "0.9"};
    fprintf(out,
            "<one id=\"J1_%ld\"/>\n"
            "<I id=\"I_%ld\" inertance=\"L\" state=\"p_%ld\"/>\n"
            "<R id=\"R_%ld\" resistance=\"R\"/>\n"
            "<zero id=\"J0_%ld\"/>\n"
            "<C id=\"C_%ld\" capacitance=\"C\" state=\"q_%ld\" init=\"%s\"/>\n"
            "<bond id=\"i%ld\" from=\"J1_%ld\" to=\"I_%ld\"/>\n"
            "<bond id=\"r%ld\" from=\"J1_%ld\" to=\"R_%ld\"/>\n"
            "<bond id=\"j%ld\" from=\"J1_%ld\" to=\"J0_%ld\"/>\n"
            "<bond id=\"c%ld\" from=\"J0_%ld\" to=\"C_%ld\"/>\n",
            k, k, k, k, k, k, k, init[k % 10], k, k, k, k, k, k, k, k, k, k, k, k);
    if (k < n)
        fprintf(out, "<bond id=\"n%ld\" from=\"J0_%ld\" to=\"J1_%ld\"/>\n", k, k, k + 1);
    else
        fprintf(out, "<bond id=\"l\" from=\"J0_%ld\" to=\"RL\"/>\n", k);
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr,
                "usage: %s N FILE   (the chain of chain.md as libbond XML; FILE - is "
                "stdout)\n",
                argv[0]);
        return 2;
    }
    char *end = NULL;
    errno = 0;
    long n = strtol(argv[1], &end, 10);
    if (errno || !end || *end || n < 1 || n > 100000000L) {
        fprintf(stderr, "%s: N must be an integer in [1, 1e8], not '%s'\n", argv[0], argv[1]);
        return 2;
    }
    FILE *out = strcmp(argv[2], "-") == 0 ? stdout : fopen(argv[2], "w");
    if (!out) {
        fprintf(stderr, "%s: %s: %s\n", argv[0], argv[2], strerror(errno));
        return 1;
    }
    static char buffer[1 << 20];
    setvbuf(out, buffer, _IOFBF, sizeof buffer);
    fprintf(
        out,
        "<?xml version=\"1.0\"?>\n"
        "<!-- The benchmark chain of chain.md, N = %ld stages (written by bench/genchain). -->\n"
        "<bondgraph name=\"chain%ld\">\n"
        "<parameter name=\"L\" value=\"1\"/>\n"
        "<parameter name=\"R\" value=\"0.5\"/>\n"
        "<parameter name=\"C\" value=\"1\"/>\n"
        "<parameter name=\"RL\" value=\"1\"/>\n"
        "<parameter name=\"E\" value=\"1\"/>\n"
        "<Se id=\"Se\" effort=\"E\"/>\n"
        "<R id=\"RL\" resistance=\"RL\"/>\n"
        "<bond id=\"s\" from=\"Se\" to=\"J1_1\"/>\n",
        n, n);
    for (long k = 1; k <= n; k++) write_stage(out, k, n);
    fprintf(out, "</bondgraph>\n");
    int failed = ferror(out);
    if (out != stdout)
        failed |= fclose(out) != 0;
    else
        failed |= fflush(out) != 0;
    if (failed) {
        fprintf(stderr, "%s: writing %s failed\n", argv[0], argv[2]);
        return 1;
    }
    return 0;
}
