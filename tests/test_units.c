/* Units: the unit strings, and the dimension check that bg_graph_finish runs. The expected
 * dimensions are worked out by hand from the SI definitions (N = kg m s^-2, V = W/A, F = C/V,
 * H = V s/A, ohm = V/A) and the laws (e = q/C, f = p/L, e = R f, e1 = n e2, e1 = r f2). */
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "internal.h"

/* Exponents over kg m s A K mol cd, as written (not doubled). */
typedef struct {
    double e[BG_DIM_BASES];
} Exponents;

static void check_unit(const char *text, Exponents want, double want_scale)
{
    BgDim dim;
    double scale = 0;
    char error[160] = "";
    int status = bg_unit_parse(text, &dim, &scale, error, sizeof error);
    CHECK_MSG(status == 0, "'%s': refused: %s", text, error);
    if (status != 0) return;
    int same = 1;
    for (int b = 0; b < BG_DIM_BASES; b++) same &= dim.e[b] == (int)(2 * want.e[b]);
    char got[128];
    bg_dim_format(&dim, got, sizeof got);
    CHECK_MSG(same, "'%s': dimension %s", text, got);
    CHECK_MSG(fabs(scale - want_scale) <= 1e-12 * want_scale, "'%s': scale %g, not %g", text,
              scale, want_scale);
}

static void check_bad_unit(const char *text, const char *want)
{
    BgDim dim;
    double scale;
    char error[160] = "";
    int status = bg_unit_parse(text, &dim, &scale, error, sizeof error);
    CHECK_MSG(status < 0 && strstr(error, want), "'%s': %s, not an error with \"%s\"", text,
              status < 0 ? error : "accepted", want);
}

static void check_format(Exponents exponents, const char *want)
{
    BgDim dim;
    for (int b = 0; b < BG_DIM_BASES; b++) dim.e[b] = (int16_t)(2 * exponents.e[b]);
    char got[128];
    bg_dim_format(&dim, got, sizeof got);
    CHECK_MSG(strcmp(got, want) == 0, "written '%s', not '%s'", got, want);
}

static void test_parse(void)
{
    /*                          kg   m   s   A   K */
    check_unit("N s/m", (Exponents){{1, 0, -1}}, 1);
    check_unit("kg m^2", (Exponents){{1, 2}}, 1);
    check_unit("N m/rad", (Exponents){{1, 2, -2}}, 1);
    check_unit("N*m", (Exponents){{1, 2, -2}}, 1);
    check_unit("m/s^2", (Exponents){{0, 1, -2}}, 1);
    check_unit("rad/s", (Exponents){{0, 0, -1}}, 1);
    check_unit("1/s", (Exponents){{0, 0, -1}}, 1);
    check_unit("1", (Exponents){{0}}, 1);
    check_unit("s^-1", (Exponents){{0, 0, -1}}, 1);
    check_unit("J/(kg K)", (Exponents){{0, 2, -2, 0, -1}}, 1);
    check_unit("kg^0.5 m/s", (Exponents){{0.5, 1, -1}}, 1);
    check_unit("V", (Exponents){{1, 2, -3, -1}}, 1);
    check_unit("A", (Exponents){{0, 0, 0, 1}}, 1);
    check_unit("W", (Exponents){{1, 2, -3}}, 1);
    check_unit("ohm", (Exponents){{1, 2, -3, -2}}, 1);
    check_unit("\xce\xa9", (Exponents){{1, 2, -3, -2}}, 1);
    check_unit("H", (Exponents){{1, 2, -2, -2}}, 1);
    check_unit("F", (Exponents){{-1, -2, 4, 2}}, 1);
    check_unit("mol", (Exponents){{0, 0, 0, 0, 0, 1}}, 1);
    /* prefixes: scales of the SI unit */
    check_unit("kOhm", (Exponents){{1, 2, -3, -2}}, 1e3);
    check_unit("uF", (Exponents){{-1, -2, 4, 2}}, 1e-6);
    check_unit("\xc2\xb5" "F", (Exponents){{-1, -2, 4, 2}}, 1e-6);
    check_unit("mH", (Exponents){{1, 2, -2, -2}}, 1e-3);
    check_unit("g", (Exponents){{1}}, 1e-3);
    check_unit("cm^2", (Exponents){{0, 2}}, 1e-4);
    check_unit("ms", (Exponents){{0, 0, 1}}, 1e-3);
    check_unit("km", (Exponents){{0, 1}}, 1e3);
}

static void test_parse_bad(void)
{
    check_bad_unit("", "no unit");
    check_bad_unit("furlong", "unknown unit 'furlong'");
    check_bad_unit("m/s/s", "a second '/'");
    check_bad_unit("kg^x", "bad exponent");
    check_bad_unit("kg^0.3", "bad exponent");
    check_bad_unit("/s", "nothing before '/'");
    check_bad_unit("J/(kg K", "without ')'");
    check_bad_unit("m-1", "unexpected '-'");
}

static void test_format(void)
{
    check_format((Exponents){{1, 1, -2}}, "N");
    check_format((Exponents){{1, 1, -1}}, "kg m/s");
    check_format((Exponents){{0.5, 1, -1}}, "kg^0.5 m/s");
    check_format((Exponents){{0, 0, -1}}, "1/s");
    check_format((Exponents){{0}}, "1");
    check_format((Exponents){{1, 0, -1, 0, -1}}, "kg/(s K)");
    check_format((Exponents){{1, 2, -3, -2}}, "ohm");
}

/* ---- The check on models ------------------------------------------------------------------- */

/* Loads text; returns 1 if it loaded, with the first error's line and message copied out. */
static int load(const char *text, int *line, char *message, size_t size)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "units.xml", diags);
    *line = 0;
    message[0] = '\0';
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (diag->severity != BG_ERROR) continue;
        *line = diag->line;
        snprintf(message, size, "%s", diag->message);
        break;
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
    return graph != NULL;
}

static void check_loads(const char *tag, const char *text)
{
    int line;
    char message[600];
    CHECK_MSG(load(text, &line, message, sizeof message), "%s: line %d: %s", tag, line, message);
}

/* Refused with an error at line that contains each of the texts (NULL-terminated). */
static void check_refused(const char *tag, const char *text, int want_line, const char *const *want)
{
    int line;
    char message[600];
    int loaded = load(text, &line, message, sizeof message);
    CHECK_MSG(!loaded, "%s: loaded", tag);
    CHECK_MSG(line == want_line, "%s: error at line %d, not %d: %s", tag, line, want_line,
              message);
    for (int i = 0; want[i]; i++)
        CHECK_MSG(strstr(message, want[i]), "%s: \"%s\" is not in: %s", tag, want[i], message);
}

/* An electrical series RLC; capacitance_unit replaces the capacitor's unit. */
static char *rlc(const char *capacitance_unit, const char *extra)
{
    return bg_strprintf("<bondgraph>\n"                                               /* 1 */
                        "<parameter name='V' value='5' unit='V'/>\n"                  /* 2 */
                        "<parameter name='Rs' value='12' unit='ohm'/>\n"              /* 3 */
                        "<parameter name='L' value='0.5' unit='H'/>\n"                /* 4 */
                        "<parameter name='Cap' value='0.02' unit='%s'/>\n"            /* 5 */
                        "<Se id='source' effort='V'/>\n"                              /* 6 */
                        "<one id='loop'/>\n"                                          /* 7 */
                        "<I id='inductor' inertance='L' state='lambda'/>\n"           /* 8 */
                        "<C id='cap' capacitance='Cap' state='q'/>\n"                 /* 9 */
                        "<R id='resistor' resistance='Rs'/>\n"                        /* 10 */
                        "<bond id='b1' from='source' to='loop'/>\n"                   /* 11 */
                        "<bond id='b2' from='loop' to='inductor'/>\n"                 /* 12 */
                        "<bond id='b3' from='loop' to='cap'/>\n"                      /* 13 */
                        "<bond id='b4' from='loop' to='resistor'/>\n"                 /* 14 */
                        "%s</bondgraph>\n",
                        capacitance_unit, extra);
}

static void test_domains(void)
{
    char *text = rlc("F", "");
    check_loads("RLC in V, A, H, F, ohm", text);
    bg_free(text);
    /* e = q/C with q = A s (the flow integrated) and C in kg: A s/kg, not the source's V */
    text = rlc("kg", "");
    check_refused("C in kg", text, 9,
                  (const char *const[]){"C 'cap'", "capacitance", "s A/kg", "V", NULL});
    bg_free(text);
    /* the inductor's flux is V s = Wb; its initial value in A is not one */
    text = rlc("F", "<parameter name='i0' value='1' unit='A'/>\n");
    check_loads("an unused parameter in A", text);
    bg_free(text);
    /* a parameter without a unit learns its dimension from the law it is in: a resistance
     * given as a bare number is then an ohm, and adding it to the inductance is an error */
    const char *no_unit =
        "<bondgraph>\n"
        "<parameter name='V' value='5' unit='V'/>\n"
        "<parameter name='Rs' value='12'/>\n"
        "<parameter name='L' value='0.5' unit='H'/>\n"
        "<parameter name='x' value='Rs + L'/>\n" /* 5 */
        "<Se id='source' effort='V'/>\n"
        "<one id='loop'/>\n"
        "<I id='inductor' inertance='L'/>\n"
        "<R id='resistor' resistance='Rs'/>\n"
        "<bond id='b1' from='source' to='loop'/>\n"
        "<bond id='b2' from='loop' to='inductor'/>\n"
        "<bond id='b4' from='loop' to='resistor'/>\n"
        "</bondgraph>\n";
    check_refused("a resistance learned", no_unit, 5,
                  (const char *const[]){"parameter 'x'", "adds ohm and H", NULL});

    /* mechanical: a mass in kg on a force in N; a rotor in kg m^2 on a torque in N m; the
     * rotor's inertia on a force is kg m^2 against N: f = p/J = N s/(kg m^2) = 1/(m s), the
     * bond's flow W/N = m/s */
    static const char mass_text[] = "<bondgraph>\n"
                                    "<parameter name='F' value='1' unit='%s'/>\n"
                                    "<parameter name='m' value='2' unit='%s'/>\n"
                                    "<Se id='push' effort='F'/>\n"
                                    "<I id='mass' inertance='m'/>\n" /* 5 */
                                    "<bond id='b1' from='push' to='mass'/>\n"
                                    "</bondgraph>\n";
    text = bg_strprintf(mass_text, "N", "kg");
    check_loads("a mass on a force", text);
    bg_free(text);
    text = bg_strprintf(mass_text, "N m", "kg m^2");
    check_loads("a rotor on a torque", text);
    bg_free(text);
    text = bg_strprintf(mass_text, "N", "kg m^2");
    check_refused("a rotor on a force", text, 5,
                  (const char *const[]){"I 'mass'", "inertance", "1/(m s)", "m/s", NULL});
    bg_free(text);

    /* a transformer: a lever's ratio is a number; a ratio in m gives port 1 an effort of
     * m N = J where the source pushes with N */
    static const char lever_text[] = "<bondgraph>\n"
                                     "<parameter name='F' value='3' unit='N'/>\n"
                                     "<parameter name='n' value='2.5' unit='%s'/>\n"
                                     "<parameter name='m' value='0.5' unit='kg'/>\n"
                                     "<Se id='push' effort='F'/>\n"
                                     "<TF id='lever' modulus='n'/>\n" /* 6 */
                                     "<I id='mass' inertance='m'/>\n"
                                     "<bond id='b1' from='push' to='lever'/>\n"
                                     "<bond id='b2' from='lever' to='mass'/>\n"
                                     "</bondgraph>\n";
    text = bg_strprintf(lever_text, "1");
    check_loads("a lever", text);
    bg_free(text);
    text = bg_strprintf(lever_text, "m");
    check_refused("a lever in m", text, 6,
                  (const char *const[]){"TF 'lever'", "modulus", "J", "N", NULL});
    bg_free(text);
}

static void test_expressions(void)
{
    const char *const text =
        "<bondgraph>\n"
        "<parameter name='m' value='2' unit='kg'/>\n"
        "<parameter name='F' value='1' unit='N'/>\n"
        "<parameter name='p' value='3*m + F'/>\n" /* 4 */
        "<Se id='u' effort='F'/>\n"
        "<I id='mass' inertance='m'/>\n"
        "<bond id='b1' from='u' to='mass'/>\n"
        "</bondgraph>\n";
    check_refused("a sum", text, 4, (const char *const[]){"parameter 'p'", "adds kg and N", NULL});
    const char *const function =
        "<bondgraph>\n"
        "<parameter name='m' value='2' unit='kg'/>\n"
        "<signal name='s' value='sin(m)'/>\n" /* 3 */
        "</bondgraph>\n";
    check_refused("a function", function, 3,
                  (const char *const[]){"signal 's'", "sin of kg", "dimensionless", NULL});
    /* in an element's attribute: the element and the attribute are named; a number in a sum
     * takes the other term's dimension, t is in s, and w t is an angle */
    const char *const attribute =
        "<bondgraph>\n"
        "<parameter name='A' value='2' unit='N'/>\n"
        "<parameter name='w' value='2' unit='rad/s'/>\n"
        "<parameter name='m' value='2' unit='kg'/>\n"
        "<Se id='u' effort='A*sin(w*t) + 0.5 + m'/>\n" /* 5 */
        "<I id='mass' inertance='m'/>\n"
        "<bond id='b1' from='u' to='mass'/>\n"
        "</bondgraph>\n";
    check_refused("an attribute", attribute, 5,
                  (const char *const[]){"Se 'u': attribute 'effort'", "adds N and kg", NULL});
    /* a unit with a prefix: the value is not rescaled, so it is refused with its SI value */
    const char *const prefixed = "<bondgraph>\n"
                                 "<parameter name='La' value='500' unit='mH'/>\n"
                                 "</bondgraph>\n";
    check_refused("a prefix", prefixed, 2,
                  (const char *const[]){"parameter 'La'", "'mH' is 0.001 H", NULL});
    const char *const bad = "<bondgraph>\n"
                            "<parameter name='x' value='1' unit='furlong'/>\n"
                            "</bondgraph>\n";
    check_refused("a bad unit", bad, 2,
                  (const char *const[]){"parameter 'x'", "unknown unit 'furlong'", NULL});
}

/* A model without units is not checked: exp(t) plus a flow loads. */
static void test_no_units(void)
{
    static const char text[] = "<bondgraph>\n"
                               "<parameter name='k' value='2'%s/>\n"
                               "<MSe id='u' effort='exp(t) + flow(b1)'/>\n" /* 3 */
                               "<I id='mass' inertance='k'/>\n"
                               "<bond id='b1' from='u' to='mass'/>\n"
                               "</bondgraph>\n";
    char *plain = bg_strprintf(text, "");
    check_loads("no units", plain);
    bg_free(plain);
    /* one unit anywhere, and the rest is checked */
    char *annotated = bg_strprintf(text, " unit='kg'");
    check_refused("one unit", annotated, 3,
                  (const char *const[]){"MSe 'u'", "exp of s", NULL});
    bg_free(annotated);
}

/* The snakeboard's units are what its laws make of them: a wrong one is found. */
static void test_snakeboard(void)
{
    FILE *file = fopen(th_path("graphs/fig2.xml"), "rb");
    CHECK(file != NULL);
    if (!file) return;
    static char text[65536];
    size_t length = fread(text, 1, sizeof text - 1, file);
    fclose(file);
    text[length] = '\0';
    check_loads("fig2", text);
    /* alpha1 of basis 1 (energy alpha1^2/2) is kg^0.5 m/s, not a momentum in kg m/s */
    const char *from = "unit=\"kg^0.5 m/s\"";
    char *at = strstr(text, from);
    CHECK(at != NULL);
    if (!at) return;
    int line = 1;
    for (const char *p = text; p < at; p++) line += *p == '\n';
    char *changed = bg_strprintf("%.*sunit=\"kg m/s\"%s", (int)(at - text), text,
                                 at + strlen(from));
    int got_line;
    char message[600];
    CHECK(!load(changed, &got_line, message, sizeof message));
    CHECK_MSG(strstr(message, "kg m/s") && strstr(message, "kg^0.5 m/s"), "fig2: %s", message);
    (void)line;
    bg_free(changed);
}

/* Units declared on outputs, signals and integrals: checked like a parameter's. A mass of
 * kg under a force of N: its flow is m/s, its integral m. */
static void test_declared(void)
{
    static const char model[] =
        "<bondgraph>\n"
        "  <parameter name='m' value='2' unit='kg'/><parameter name='F0' value='1' unit='N'/>\n"
        "  <Se id='f' effort='F0'/><one id='j'/><I id='mass' inertance='m' state='p'/>\n"
        "  <bond id='b1' from='f' to='j'/><bond id='b2' from='j' to='mass'/>\n"
        "  <output name='v' value='flow(b2)' unit='%s'/>\n"
        "  <signal name='power' value='effort(b2)*flow(b2)' unit='%s'/>\n"
        "  <integral name='x' rate='flow(b2)' unit='%s'/>\n"
        "</bondgraph>\n";
    char text[1024];
    snprintf(text, sizeof text, model, "m/s", "W", "m");
    check_loads("declared units", text);
    static const char *const output_words[] = {"output 'v'", "m/s", "N", NULL};
    snprintf(text, sizeof text, model, "N", "W", "m");
    check_refused("an output in N", text, 5, output_words);
    static const char *const signal_words[] = {"power", "W", NULL};
    snprintf(text, sizeof text, model, "m/s", "J", "m");
    check_refused("a power in J", text, 6, signal_words);
    static const char *const integral_words[] = {"x", "m", NULL};
    snprintf(text, sizeof text, model, "m/s", "W", "s");
    check_refused("a position in s", text, 7, integral_words);
    static const char *const prefix_words[] = {"'x': unit 'mm' is 0.001 m", NULL};
    snprintf(text, sizeof text, model, "m/s", "W", "mm");
    check_refused("a position in mm", text, 7, prefix_words);
}

void suite_units(void)
{
    test_parse();
    test_parse_bad();
    test_format();
    test_domains();
    test_expressions();
    test_no_units();
    test_declared();
    test_snakeboard();
}
