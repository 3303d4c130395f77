/* bond sweep (cli/cmd_sweep.c, sweep_*.c): run through the binary BG_BOND names, on models
 * written to a fresh directory.
 *
 * What is checked, against what:
 *   - the metrics of a mass pushed through a damper, p' = F - b p / m from p = 0, against the
 *     closed form p(t) = (F m / b)(1 - e^(-b t / m)) on a grid over F and b: final(p) and
 *     max(p) (p rises monotonically: the last row) within 1e-7 relative (IDA at rtol 1e-10);
 *     at(T, p) at a row's time, the same; integral(p) and mean(p) from the trapezoidal rule on
 *     rows dt apart, whose error is at most T dt^2 / 12 max|p''| = T dt^2 / 12 F b / m (p'' =
 *     -(b/m) p', |p'| <= F), plus the solver's;
 *   - the same table from -j 1, -j 2 and (where mpirun and bond-mpi are) 2 MPI ranks: byte for
 *     byte;
 *   - a run that fails (an inertance of 0, refused when compiled) is a row with status failed
 *     and the model's message, the others ok;
 *   - --resume: the table cut after two rows and part of a third gives back the whole table;
 *   - --random with a seed: the same runs twice, within the ranges; --latin: each of the N strata
 *     of each range holds exactly one run;
 *   - --from CSV: one run per row, with its values;
 *   - refusals: an unknown parameter, a metric on an unknown column, a nested aggregate, --grid
 *     with --random: exit 1 or 2 with the name in the message;
 *   - --plot: a PNG of a line and of a map (the files' magic number). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"
#include "support.h"

static const char *bond;
static char work[] = "/tmp/bg-sweep-XXXXXX";

static const char damper_model[] =
    "<?xml version=\"1.0\"?>\n"
    "<bondgraph name=\"damper\">\n"
    "  <parameter name=\"F\" value=\"1\"/>\n"
    "  <parameter name=\"b\" value=\"1\"/>\n"
    "  <parameter name=\"m\" value=\"2\"/>\n"
    "  <Se id=\"push\" effort=\"F\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <I id=\"mass\" inertance=\"m\" state=\"p\"/>\n"
    "  <R id=\"damper\" resistance=\"b\"/>\n"
    "  <bond id=\"b1\" from=\"push\" to=\"j\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"mass\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"damper\"/>\n"
    "</bondgraph>\n";



/* The table's rows split into fields (at most 16 fields of at most 40 rows). */
typedef struct {
    int n_rows, n_fields;
    char field[40][16][256];
} Table;

static int read_table(const char *path, Table *t)
{
    memset(t, 0, sizeof *t);
    FILE *file = fopen(path, "r");
    if (!file) return -1;
    char line[4096];
    int row = -1;
    while (fgets(line, sizeof line, file) && row < 39) {
        line[strcspn(line, "\n")] = '\0';
        if (row >= 0) {
            int f = 0;
            char *p = line;
            while (f < 16) {
                char *comma = *p == '"' ? NULL : strchr(p, ',');
                size_t n = comma ? (size_t)(comma - p) : strlen(p);
                snprintf(t->field[row][f], sizeof t->field[row][f], "%.*s", (int)n, p);
                f++;
                if (!comma) break;
                p = comma + 1;
            }
            if (row == 0) t->n_fields = f;
        }
        row++;
    }
    t->n_rows = row < 0 ? 0 : row;
    fclose(file);
    return 0;
}

static double num(const Table *t, int row, int field)
{
    return strtod(t->field[row][field], NULL);
}

static void test_metrics(const char *model)
{
    const double m = 2, T = 4, dt = 0.01;
    int status = run_shellf("'%s' sweep '%s' -t 4 --dt 0.01 --rtol 1e-10 --atol 1e-12 -q -j 2 "
                       "--grid F=0.5:2:4 --grid b=0.5:1.5:3 --metric 'fin=final(p)' "
                       "--metric 'top=max(p)' --metric 'half=at(2, p)' --metric 'area=integral(p)' "
                       "--metric 'avg=mean(p)' --metric 'v=final(p)/m' -o %s/grid.csv 2> %s/grid.err",
                       bond, model, work, work);
    CHECK_MSG(status == 0, "bond sweep exited %d", status);
    char path[200];
    snprintf(path, sizeof path, "%s/grid.csv", work);
    static Table t;
    CHECK(read_table(path, &t) == 0);
    CHECK_MSG(t.n_rows == 12, "%d runs, want 4 x 3", t.n_rows);
    double worst = 0, worst_sum = 0;
    for (int r = 0; r < t.n_rows; r++) {
        double F = num(&t, r, 1), b = num(&t, r, 2);
        /* the grid: F slowest, each axis from LO to HI */
        CHECK(num(&t, r, 0) == r + 1);
        CHECK(fabs(F - (0.5 + 0.5 * (r / 3))) < 1e-15 && fabs(b - (0.5 + 0.5 * (r % 3))) < 1e-15);
        double tau = m / b, scale = F * m / b;
        double p_end = scale * (1 - exp(-T / tau)), p_half = scale * (1 - exp(-2 / tau));
        double area = scale * (T - tau * (1 - exp(-T / tau)));
        double sum_bound = T * dt * dt / 12 * F * b / m + 1e-7 * area;
        double values[] = {p_end, p_end, p_half, p_end / m};
        int fields[] = {3, 4, 5, 8};
        for (int k = 0; k < 4; k++) {
            double e = fabs(num(&t, r, fields[k]) - values[k]) / fabs(values[k]);
            if (e > worst) worst = e;
        }
        double e_area = fabs(num(&t, r, 6) - area), e_mean = fabs(num(&t, r, 7) - area / T);
        worst_sum = fmax(worst_sum, fmax(e_area / sum_bound, e_mean * T / sum_bound));
        CHECK_STR(t.field[r][9], "ok");
        CHECK(num(&t, r, 10) > 0);
    }
    CHECK_MSG(worst < 1e-7, "final, max, at or final/m off by %g relative", worst);
    CHECK_MSG(worst_sum <= 1, "integral or mean off by %g of the trapezoidal bound", worst_sum);
    fprintf(stderr, "  note: [sweep] 12 runs vs the closed form: %.2g relative; sums %.2g of "
            "their bound\n", worst, worst_sum);

    /* the same table whatever the workers */
    CHECK(run_shellf("'%s' sweep '%s' -t 4 --dt 0.01 --rtol 1e-10 --atol 1e-12 -q -j 1 "
                "--grid F=0.5:2:4 --grid b=0.5:1.5:3 --metric 'fin=final(p)' "
                "--metric 'top=max(p)' --metric 'half=at(2, p)' --metric 'area=integral(p)' "
                "--metric 'avg=mean(p)' --metric 'v=final(p)/m' > %s/grid1.csv 2> /dev/null",
                bond, model, work) == 0);
    CHECK(run_shellf("cmp -s %s/grid.csv %s/grid1.csv", work, work) == 0);
    const char *mpi_bond = getenv("BG_BOND_MPI");
    if (mpi_bond && access(mpi_bond, X_OK) == 0 && run_shellf("command -v mpirun > /dev/null") == 0) {
        int mpi = run_shellf("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
                        "OMPI_MCA_plm_rsh_agent= timeout 300 mpirun --oversubscribe -np 2 '%s' "
                        "sweep '%s' -t 4 --dt 0.01 --rtol 1e-10 --atol 1e-12 -q "
                        "--grid F=0.5:2:4 --grid b=0.5:1.5:3 --metric 'fin=final(p)' "
                        "--metric 'top=max(p)' --metric 'half=at(2, p)' "
                        "--metric 'area=integral(p)' --metric 'avg=mean(p)' "
                        "--metric 'v=final(p)/m' -o %s/grid_mpi.csv > %s/mpi.out 2>&1",
                        mpi_bond, model, work, work);
        CHECK_MSG(mpi == 0, "mpirun -np 2 bond-mpi sweep exited %d (see %s/mpi.out)", mpi, work);
        CHECK_MSG(run_shellf("cmp -s %s/grid.csv %s/grid_mpi.csv", work, work) == 0,
                  "the 2-rank MPI table differs from the threaded one");
    } else {
        fprintf(stderr, "  note: [sweep] no bond-mpi or mpirun: the MPI sweep is not tested\n");
    }

    /* --resume from the table cut short: two rows and part of a third */
    CHECK(run_shellf("head -3 %s/grid.csv > %s/part.csv && head -4 %s/grid.csv | tail -1 | "
                "cut -c1-5 | tr -d '\\n' >> %s/part.csv", work, work, work, work) == 0);
    CHECK(run_shellf("'%s' sweep '%s' -t 4 --dt 0.01 --rtol 1e-10 --atol 1e-12 -q -j 2 "
                "--grid F=0.5:2:4 --grid b=0.5:1.5:3 --metric 'fin=final(p)' "
                "--metric 'top=max(p)' --metric 'half=at(2, p)' --metric 'area=integral(p)' "
                "--metric 'avg=mean(p)' --metric 'v=final(p)/m' --resume -o %s/part.csv 2> /dev/null",
                bond, model, work) == 0);
    CHECK_MSG(run_shellf("cmp -s %s/grid.csv %s/part.csv", work, work) == 0,
              "--resume did not give back the whole table");
    /* a resumed table with another sweep's header is refused */
    CHECK(run_shellf("'%s' sweep '%s' -t 4 -q --grid F=1:2:2 --metric 'x=final(p)' --resume "
                "-o %s/part.csv 2> %s/resume.err", bond, model, work, work) == 1);
    char *err = NULL;
    snprintf(path, sizeof path, "%s/resume.err", work);
    CHECK((err = read_whole_file(path, NULL)) && strstr(err, "part.csv:1:") && strstr(err, "header"));
    free(err);
}

static void test_failures_and_plans(const char *model)
{
    char path[200];
    static Table t;
    /* m = 0: an inertance of 0, refused when the run is compiled */
    CHECK(run_shellf("'%s' sweep '%s' -t 1 -q --grid m=0:1:2 --metric 'x=final(p)' -o %s/fail.csv "
                "2> /dev/null", bond, model, work) == 0);
    snprintf(path, sizeof path, "%s/fail.csv", work);
    CHECK(read_table(path, &t) == 0 && t.n_rows == 2);
    CHECK_STR(t.field[0][3], "failed");
    CHECK_MSG(strstr(t.field[0][5], "mass") != NULL, "the failed run's error: %s", t.field[0][5]);
    CHECK_STR(t.field[0][2], "nan");
    CHECK_STR(t.field[1][3], "ok");

    /* --random: reproducible, in range; --latin: one run per stratum */
    for (int latin = 0; latin < 2; latin++) {
        const char *flag = latin ? "--latin" : "";
        CHECK(run_shellf("'%s' sweep '%s' -t 0.1 -q --random F=1:3 --random b=2:4 --samples 8 "
                    "--seed 42 %s --metric 'x=final(p)' -o %s/r1.csv 2> /dev/null && "
                    "'%s' sweep '%s' -t 0.1 -q --random F=1:3 --random b=2:4 --samples 8 "
                    "--seed 42 %s --metric 'x=final(p)' -j 1 -o %s/r2.csv 2> /dev/null && "
                    "cmp -s %s/r1.csv %s/r2.csv", bond, model, flag, work, bond, model, flag,
                    work, work, work) == 0);
        snprintf(path, sizeof path, "%s/r1.csv", work);
        CHECK(read_table(path, &t) == 0 && t.n_rows == 8);
        int strata[2][8] = {{0}};
        for (int r = 0; r < t.n_rows; r++) {
            double F = num(&t, r, 1), b = num(&t, r, 2);
            CHECK(F >= 1 && F <= 3 && b >= 2 && b <= 4);
            strata[0][(int)floor((F - 1) / 2 * 8)]++;
            strata[1][(int)floor((b - 2) / 2 * 8)]++;
        }
        if (latin)
            for (int k = 0; k < 8; k++) CHECK(strata[0][k] == 1 && strata[1][k] == 1);
    }
    CHECK(run_shellf("'%s' sweep '%s' -t 0.1 -q --random F=1:3 --samples 4 --seed 1 "
                "--metric 'x=final(p)' > %s/s1.csv 2>/dev/null && '%s' sweep '%s' -t 0.1 -q "
                "--random F=1:3 --samples 4 --seed 2 --metric 'x=final(p)' > %s/s2.csv "
                "2>/dev/null && ! cmp -s %s/s1.csv %s/s2.csv", bond, model, work, bond, model,
                work, work, work) == 0);

    /* --from CSV */
    snprintf(path, sizeof path, "%s/runs.csv", work);
    FILE *runs = fopen(path, "w");
    if (runs) {
        fputs("b,F\n1,2\n3,0.5\n", runs);
        fclose(runs);
    }
    CHECK(run_shellf("'%s' sweep '%s' -t 0.5 -q --from %s/runs.csv --metric 'x=final(p)' "
                "-o %s/from.csv 2> /dev/null", bond, model, work, work) == 0);
    snprintf(path, sizeof path, "%s/from.csv", work);
    CHECK(read_table(path, &t) == 0 && t.n_rows == 2);
    CHECK(num(&t, 0, 1) == 1 && num(&t, 0, 2) == 2 && num(&t, 1, 1) == 3 && num(&t, 1, 2) == 0.5);
    double want = 0.5 * 2 / 3 * (1 - exp(-0.5 * 3 / 2));
    CHECK_MSG(fabs(num(&t, 1, 3) - want) < 1e-6 * want, "from CSV: %g, want %g", num(&t, 1, 3),
              want);

    /* refusals */
    struct {
        const char *args, *says;
        int status;
    } bad[] = {{"--grid mass=1:2:2 --metric 'x=final(p)'", "mass", 1},
               {"--grid F=1:2:2 --metric 'x=final(q)'", "q", 1},
               {"--grid F=1:2:2 --metric 'x=final(max(p))'", "nest", 1},
               {"--grid F=1:2:2 --random b=1:2 --samples 2 --metric 'x=final(p)'", "mix", 2},
               {"--grid F=1:2 --metric 'x=final(p)'", "LO:HI:N", 2},
               {"--grid F=1:2:2 -p F=3 --metric 'x=final(p)'", "both", 2}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int status = run_shellf("'%s' sweep '%s' -t 0.1 -q %s > /dev/null 2> %s/bad.err", bond, model,
                           bad[i].args, work);
        snprintf(path, sizeof path, "%s/bad.err", work);
        char *text = read_whole_file(path, NULL);
        CHECK_MSG(status == bad[i].status && text && strstr(text, bad[i].says),
                  "sweep %s: exit %d, want %d with '%s': %s", bad[i].args, status, bad[i].status,
                  bad[i].says, text ? text : "");
        free(text);
    }
    /* max(a, b) with two arguments is the pointwise function, inside an aggregate too */
    CHECK(run_shellf("'%s' sweep '%s' -t 1 -q --grid F=1:1:1 --metric 'x=final(max(p, 10))' "
                "--metric 'y=max(final(p), 10)' -o %s/max.csv 2> /dev/null", bond, model, work) == 0);
    snprintf(path, sizeof path, "%s/max.csv", work);
    CHECK(read_table(path, &t) == 0 && t.n_rows == 1 && num(&t, 0, 2) == 10 && num(&t, 0, 3) == 10);

    /* Fig. 4: kw is set at run time; controller.kw, which the composite derives from kw, cannot
     * be, and each run compiles with it instead. Both at the file's value (2): the file's own
     * run, as bond simulate makes it (the compile per run is bond simulate's compile: the same
     * bits; set_param's unfolded evaluation rounds differently: 1e-12) */
    const char *fig4 = th_path("graphs/fig4.xml");
    CHECK(run_shellf("'%s' simulate '%s' -t 10 -q -o %s/fig4.csv 2> /dev/null && '%s' sweep '%s' "
                     "-t 10 -q --grid kw=2:2:1 --metric 'x=final(board.x)' -o %s/kw.csv 2> "
                     "/dev/null && '%s' sweep '%s' -t 10 -q --grid controller.kw=2:2:1 --metric "
                     "'x=final(board.x)' -o %s/ckw.csv 2> /dev/null", bond, fig4, work, bond, fig4,
                     work, bond, fig4, work) == 0);
    snprintf(path, sizeof path, "%s/fig4.csv", work);
    char *csv = read_whole_file(path, NULL);
    double final_x = NAN;
    if (csv) { /* the last row's board.x: the column after t, alpha1, alpha2, alpha3 */
        char *header_end = strchr(csv, '\n'), *last = csv + strlen(csv) - 1;
        while (last > csv && last[-1] != '\n') last--;
        int column = -1, c = 0;
        for (char *f = csv; header_end && f < header_end; c++) {
            size_t n = strcspn(f, ",\n");
            if (n == 7 && strncmp(f, "board.x", 7) == 0) column = c;
            f += n + 1;
        }
        char *field = last;
        for (int k = 0; k < column && field; k++) {
            field = strchr(field, ',');
            if (field) field++;
        }
        if (column >= 0 && field) final_x = strtod(field, NULL);
    }
    free(csv);
    snprintf(path, sizeof path, "%s/kw.csv", work);
    CHECK(read_table(path, &t) == 0 && t.n_rows == 1);
    CHECK_MSG(fabs(num(&t, 0, 2) - final_x) <= 1e-12 * fabs(final_x), "kw at run time: %.17g, "
              "bond simulate %.17g", num(&t, 0, 2), final_x);
    snprintf(path, sizeof path, "%s/ckw.csv", work);
    CHECK(read_table(path, &t) == 0 && t.n_rows == 1);
    CHECK_MSG(num(&t, 0, 2) == final_x, "controller.kw compiled per run: %.17g, bond simulate "
              "%.17g", num(&t, 0, 2), final_x);

    /* --plot: a line and a map */
    static const unsigned char png[] = {0x89, 'P', 'N', 'G'};
    const char *plans[] = {"--grid F=1:3:5", "--grid F=1:3:3 --grid b=1:2:3"};
    for (int k = 0; k < 2; k++) {
        CHECK(run_shellf("'%s' sweep '%s' -t 0.5 -q %s --metric 'x=final(p)' --plot %s/plot%d.png "
                    "-o %s/plot.csv 2> /dev/null", bond, model, plans[k], work, k, work) == 0);
        snprintf(path, sizeof path, "%s/plot%d.png", work, k);
        char *image = read_whole_file(path, NULL);
        CHECK_MSG(image && memcmp(image, png, 4) == 0, "--plot %s wrote no PNG", plans[k]);
        free(image);
    }
}

void suite_sweep(void)
{
    bond = getenv("BG_BOND");
    if (!bond || access(bond, X_OK) != 0) {
        th_fail(__FILE__, __LINE__, "BG_BOND is not set: run the tests with `make check`");
        return;
    }
    if (!mkdtemp(work)) {
        th_fail(__FILE__, __LINE__, "mkdtemp failed");
        return;
    }
    char model[200];
    snprintf(model, sizeof model, "%s/damper.xml", work);
    FILE *file = fopen(model, "w");
    CHECK(file && fputs(damper_model, file) >= 0 && fclose(file) == 0);
    test_metrics(model);
    test_failures_and_plans(model);
    remove_dir(work);
}
