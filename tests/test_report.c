/* bond report, seen from outside and in a browser. The page's data against laws and against
 * `bond simulate`: on the RC decay (q(0) = 1, R = C = 1) the 0-junction's two bonds carry
 * opposite powers at every frame (power balance), bond b1's effort and flow are q = e^-t and
 * -e^-t (analytic), and e_b1 * f_b1 is the capacitor's power column P_cap of
 * `bond simulate --power` and e_b1 is the e_b1 of `bond simulate --bond-variables`, digit
 * for digit. The page is self-contained (nothing fetched), escapes the model's name, keeps at
 * most 521 frames of a long run, and says why a model in derivative causality has no
 * port-Hamiltonian form. When `chromium` is on PATH, it loads the Fig. 4 page headless with
 * #selftest, which makes the page check its own drawing (every bond has a power at the first
 * and the last frame, the slider changes them, no errors), reads the result from the dumped
 * DOM, and keeps a screenshot in build/tests/report.png; without chromium it says so and
 * skips that part.
 *
 * Runs the binary named by BG_BOND (the Makefile sets it) in a fresh directory under /tmp. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"
#include "support.h"

static const char *bond_path;
static char work_dir[64];

static const char rc_model[] = "<?xml version=\"1.0\"?>\n"
                               "<bondgraph name=\"rc\">\n"
                               "  <parameter name=\"R1\" value=\"1\" unit=\"ohm\"/>\n"
                               "  <parameter name=\"C1\" value=\"1\"/>\n"
                               "  <zero id=\"j\"/>\n"
                               "  <C id=\"cap\" capacitance=\"C1\" state=\"q\" init=\"1\"/>\n"
                               "  <R id=\"res\" resistance=\"R1\"/>\n"
                               "  <bond id=\"b1\" from=\"j\" to=\"cap\"/>\n"
                               "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
                               "</bondgraph>\n";

static const char *in_dir(const char *name)
{
    static char buffers[8][512];
    static int next;
    char *buf = buffers[next++ % 8];
    snprintf(buf, sizeof buffers[0], "%s/%s", work_dir, name);
    return buf;
}

static void write_text(const char *path, const char *text)
{
    FILE *file = fopen(path, "w");
    if (!file) {
        th_fail(__FILE__, __LINE__, "cannot write %s", path);
        return;
    }
    fputs(text, file);
    fclose(file);
}


/* Runs a shell command; its exit status, or -1 when it did not exit normally. */

/* Every `bond report` renders through Graphviz, and the sanitizer build of `bond` leaks what
 * Graphviz leaks (tests/lsan.supp, as tests/test_render.c): its processes get that file and a
 * stack unwind deep enough to name Graphviz's functions. No effect on a normal build. */
static void with_sanitizer_env(int on)
{
    static char *saved_asan, *saved_lsan;
    if (on) {
        const char *asan = getenv("ASAN_OPTIONS"), *lsan = getenv("LSAN_OPTIONS");
        saved_asan = asan ? strdup(asan) : NULL;
        saved_lsan = lsan ? strdup(lsan) : NULL;
        char text[1024];
        snprintf(text, sizeof text, "%s%sfast_unwind_on_malloc=0", asan ? asan : "",
                 asan ? ":" : "");
        setenv("ASAN_OPTIONS", text, 1);
        snprintf(text, sizeof text, "suppressions=%s", th_path("tests/lsan.supp"));
        setenv("LSAN_OPTIONS", text, 1);
        return;
    }
    if (saved_asan) setenv("ASAN_OPTIONS", saved_asan, 1);
    else unsetenv("ASAN_OPTIONS");
    if (saved_lsan) setenv("LSAN_OPTIONS", saved_lsan, 1);
    else unsetenv("LSAN_OPTIONS");
    free(saved_asan);
    free(saved_lsan);
    saved_asan = saved_lsan = NULL;
}

/* ---- A small JSON reader: enough to find keys and walk arrays -------------------------------- */

/* The value of key in the object at text (no nesting of the key is searched); NULL if none. */
static const char *json_key(const char *text, const char *key)
{
    const char *p = text;
    json_space(&p);
    if (*p != '{') return NULL;
    p++;
    for (;;) {
        json_space(&p);
        const char *name = p;
        if (json_skip_string(&p) < 0) return NULL;
        size_t length = (size_t)(p - name) - 2;
        json_space(&p);
        if (*p++ != ':') return NULL;
        json_space(&p);
        if (length == strlen(key) && strncmp(name + 1, key, length) == 0) return p;
        if (json_skip(&p) < 0) return NULL;
        json_space(&p);
        if (*p++ != ',') return NULL;
    }
}

/* Element i of the array at text; NULL if there is none. */
static const char *json_at(const char *text, int i)
{
    const char *p = text;
    json_space(&p);
    if (*p++ != '[') return NULL;
    for (int k = 0;; k++) {
        json_space(&p);
        if (*p == ']') return NULL;
        if (k == i) return p;
        if (json_skip(&p) < 0) return NULL;
        json_space(&p);
        if (*p++ != ',') return NULL;
    }
}

static int json_length(const char *text)
{
    int n = 0;
    while (json_at(text, n)) n++;
    return n;
}

/* The index of the string name in the array of strings at text; -1 if absent. */
static int json_index_of(const char *text, const char *name)
{
    char quoted[256];
    snprintf(quoted, sizeof quoted, "\"%s\"", name);
    for (int i = 0;; i++) {
        const char *item = json_at(text, i);
        if (!item) return -1;
        if (strncmp(item, quoted, strlen(quoted)) == 0) return i;
    }
}

/* ---- The page ---------------------------------------------------------------------------- */

typedef struct {
    char *html;
    char *json;         /* the text of the report-data element, NUL-terminated (a copy) */
    const char *data;   /* its "data" */
    const char *columns;
    int frames;
} Page;

static void page_free(Page *page)
{
    free(page->html);
    free(page->json);
    memset(page, 0, sizeof *page);
}

/* Reads the page and its data; 0, or -1 after the failed check. */
static int page_read(const char *path, Page *page)
{
    memset(page, 0, sizeof *page);
    page->html = read_whole_file(path, NULL);
    CHECK_MSG(page->html != NULL, "%s was not written", path);
    if (!page->html) return -1;
    static const char open[] = "<script type=\"application/json\" id=\"report-data\">";
    const char *start = strstr(page->html, open);
    const char *end = start ? strstr(start, "</script>") : NULL;
    CHECK_MSG(start && end, "%s: no report-data element", path);
    if (!start || !end) return -1;
    start += strlen(open);
    page->json = malloc((size_t)(end - start) + 1);
    memcpy(page->json, start, (size_t)(end - start));
    page->json[end - start] = '\0';
    const char *p = page->json;
    int valid = json_skip(&p) == 0;
    json_space(&p);
    CHECK_MSG(valid && *p == '\0', "%s: the report data is not JSON (at '%.40s')", path, p);
    if (!valid || *p) return -1;
    page->data = json_key(page->json, "data");
    page->columns = json_key(page->json, "columns");
    const char *frames = json_key(page->json, "frames");
    page->frames = frames ? atoi(frames) : 0;
    CHECK(page->data && page->columns && page->frames > 0);
    return page->data && page->columns && page->frames > 0 ? 0 : -1;
}

/* Column name at frame k (k < 0: from the end) as its text ("0.135...") in text (size
 * bytes) and as a number; NaN when absent. */
static double page_value(const Page *page, const char *name, int k, char *text, size_t size)
{
    int c = json_index_of(page->columns, name);
    const char *series = c >= 0 ? json_at(page->data, c) : NULL;
    const char *item = series ? json_at(series, k >= 0 ? k : page->frames + k) : NULL;
    if (text && size) *text = '\0';
    if (!item) return NAN;
    if (text) {
        size_t length = strcspn(item, ",] \n");
        snprintf(text, size, "%.*s", (int)length, item);
    }
    return strtod(item, NULL);
}

/* ---- A CSV from bond simulate: the header and one row ------------------------------------ */

/* The text of column name in row (1 = the first after the header; -1 = the last) of the
 * CSV csv, into text; 0, or -1. */
static int csv_field(const char *csv, const char *name, int row, char *text, size_t size)
{
    const char *line_end = strchr(csv, '\n');
    if (!line_end) return -1;
    int column = -1, c = 0;
    for (const char *p = csv; p < line_end; c++) {
        size_t length = strcspn(p, ",\n");
        if (length == strlen(name) && strncmp(p, name, length) == 0) column = c;
        p += length + 1;
    }
    if (column < 0) return -1;
    const char *line = line_end + 1;
    if (row < 0) {
        const char *last = line;
        for (const char *p = line; *p; p++)
            if (p[0] == '\n' && p[1]) last = p + 1;
        line = last;
    } else {
        for (int r = 1; r < row && line; r++) {
            line = strchr(line, '\n');
            if (line) line++;
        }
    }
    if (!line || !*line) return -1;
    for (int k = 0; k < column; k++) {
        line = strchr(line, ',');
        if (!line) return -1;
        line++;
    }
    snprintf(text, size, "%.*s", (int)strcspn(line, ",\n"), line);
    return 0;
}

/* ---- The checks -------------------------------------------------------------------------- */

static void check_usage(void)
{
    CHECK(run_shellf("'%s' report --help >/dev/null", bond_path) == 0);
    CHECK(run_shellf("'%s' report '%s' -t 1 2>/dev/null", bond_path, in_dir("rc.xml")) == 2);
    CHECK(run_shellf("'%s' report '%s' -t 1 -o '%s' 2>/dev/null", bond_path, in_dir("rc.xml"),
                    in_dir("rc.csv")) == 2);
    CHECK(run_shellf("'%s' report '%s' -t 0 -o '%s' 2>/dev/null", bond_path, in_dir("rc.xml"),
                    in_dir("x.html")) == 2);
    /* a model named .html is not overwritten by its own report */
    write_text(in_dir("model.html"), rc_model);
    CHECK(run_shellf("'%s' report '%s' -o '%s' 2>/dev/null", bond_path, in_dir("model.html"),
                    in_dir("model.html")) == 2);
    char *kept = read_whole_file(in_dir("model.html"), NULL);
    CHECK(kept && strcmp(kept, rc_model) == 0);
    free(kept);
    CHECK(run_shellf("'%s' report '%s' -o '%s' 2>/dev/null", bond_path, in_dir("missing.xml"),
                    in_dir("missing.html")) == 1);
}

/* No part of the page comes from the network. */
static void check_self_contained(const char *html)
{
    static const char *const fetches[] = {"src=",  "<link", "@import", "href=\"http",
                                          "fetch(", "XMLHttpRequest", "<iframe"};
    for (size_t i = 0; i < sizeof fetches / sizeof fetches[0]; i++)
        CHECK_MSG(strstr(html, fetches[i]) == NULL, "the page holds '%s'", fetches[i]);
    /* url() only of a fragment of the page itself (the plots' clip paths: url(#clip0)) */
    for (const char *p = html; (p = strstr(p, "url(")) != NULL; p++) {
        CHECK_MSG(p[4] == '#', "the page holds '%.40s'", p);
        if (p[4] != '#') break;
    }
    /* http(s) appears only as XML namespace names (xmlns, createElementNS), never fetched */
    for (const char *p = html; (p = strstr(p, "http")) != NULL; p++) {
        int namespace_name = strncmp(p, "http://www.w3.org/", 18) == 0;
        CHECK_MSG(namespace_name, "the page names '%.40s'", p);
        if (!namespace_name) break;
    }
}

/* The bond's group in the SVG: Graphviz writes the id's '-' as &#45;. */
static int has_bond(const char *html, const char *id)
{
    char plain[128], escaped[128];
    snprintf(plain, sizeof plain, "id=\"bond-%s\"", id);
    snprintf(escaped, sizeof escaped, "id=\"bond&#45;%s\"", id);
    return strstr(html, plain) || strstr(html, escaped);
}

/* Whether html's section holds text as PLplot's SVG writes it: each ASCII character as a
 * numeric entity (&#x48; for H). */
static int has_plot_text(const char *section, size_t length, const char *text)
{
    char spelled[256] = "";
    size_t used = 0;
    for (const char *c = text; *c && used + 8 < sizeof spelled; c++)
        used += (size_t)snprintf(spelled + used, sizeof spelled - used, "&#x%x;", (unsigned char)*c);
    const char *at = strstr(section, spelled);
    return at && (size_t)(at - section) < length;
}

/* The trajectories are PLplot's SVG inside the plots section: a panel for the state q, H with
 * its unit (J: the energy's dimension), and the audit's powers against t in seconds. */
static void check_plots(const char *html)
{
    const char *section = strstr(html, "<section id=\"plots\">");
    CHECK_MSG(section != NULL, "no plots section");
    if (!section) return;
    const char *end = strstr(section, "</section>");
    size_t length = end ? (size_t)(end - section) : strlen(section);
    const char *svg = strstr(section, "<svg");
    CHECK_MSG(svg && (size_t)(svg - section) < length, "the plots section holds no SVG");
    CHECK_MSG(!strstr(section, "could not be drawn") ||
                  (size_t)(strstr(section, "could not be drawn") - section) > length,
              "the plots were not drawn");
    CHECK(has_plot_text(section, length, "H [J]"));
    CHECK(has_plot_text(section, length, "t [s]"));
    CHECK(has_plot_text(section, length, "supply"));
}

static void check_rc_page(void)
{
    const char *page_path = in_dir("rc.html");
    CHECK(run_shellf("'%s' report '%s' -t 2 --dt 0.004 -o '%s'", bond_path, in_dir("rc.xml"),
                    page_path) == 0);
    Page page;
    if (page_read(page_path, &page) < 0) return page_free(&page);
    check_self_contained(page.html);
    CHECK(strstr(page.html, "<svg") != NULL);
    CHECK(has_bond(page.html, "b1") && has_bond(page.html, "b2"));
    check_plots(page.html);
    CHECK(strstr(page.html, "d(q)/dt") != NULL); /* the equations */
    CHECK(strstr(page.html, "<td>R1</td><td class=\"number\">1</td><td>ohm</td>") != NULL);
    CHECK(strstr(page.html, "dx/dt = (J - R) dH/dx + g u") != NULL); /* the PH form */
    CHECK(strstr(page.html, "&lt;p&gt;") == NULL && strstr(page.html, "&lt;code&gt;") == NULL);
    CHECK(strstr(page.html, "id=\"max-energy-error\"") != NULL);
    CHECK(page.frames == 501);

    /* the 0-junction's bonds carry opposite powers, frame by frame (power balance) */
    double worst = 0;
    for (int k = 0; k < page.frames; k += 50) {
        double p1 = page_value(&page, "e_b1", k, NULL, 0) * page_value(&page, "f_b1", k, NULL, 0);
        double p2 = page_value(&page, "e_b2", k, NULL, 0) * page_value(&page, "f_b2", k, NULL, 0);
        worst = fmax(worst, fabs(p1 + p2));
    }
    CHECK_NEAR(worst, 0, 1e-12);
    /* q(t) = e^-t: the capacitor's effort q/C and its flow dq/dt */
    CHECK_NEAR(page_value(&page, "t", -1, NULL, 0), 2, 1e-12);
    CHECK_NEAR(page_value(&page, "e_b1", -1, NULL, 0), exp(-2.0), 1e-6);
    CHECK_NEAR(page_value(&page, "f_b1", -1, NULL, 0), -exp(-2.0), 1e-6);

    /* the same numbers as bond simulate's */
    CHECK(run_shellf("'%s' simulate '%s' -t 2 --dt 0.004 --power --bond-variables -q -o '%s'",
                    bond_path, in_dir("rc.xml"), in_dir("rc_power.csv")) == 0);
    char *csv = read_whole_file(in_dir("rc_power.csv"), NULL);
    char text[64], page_text[64];
    if (csv && csv_field(csv, "P_cap", 1, text, sizeof text) == 0) {
        double e = page_value(&page, "e_b1", 0, NULL, 0), f = page_value(&page, "f_b1", 0, NULL, 0);
        CHECK_NEAR(e * f, strtod(text, NULL), 1e-15);
    } else {
        CHECK_MSG(0, "bond simulate --power gave no P_cap");
    }
    if (csv && csv_field(csv, "P_cap", -1, text, sizeof text) == 0) {
        double e = page_value(&page, "e_b1", -1, NULL, 0);
        double f = page_value(&page, "f_b1", -1, NULL, 0);
        CHECK_NEAR(e * f, strtod(text, NULL), 1e-15);
    }
    for (int row = 1; row <= 2; row++)
        if (csv && csv_field(csv, "e_b1", row, text, sizeof text) == 0) {
            page_value(&page, "e_b1", row - 1, page_text, sizeof page_text);
            CHECK_STR(page_text, text);
        } else {
            CHECK_MSG(0, "bond simulate --bond-variables gave no e_b1");
        }
    free(csv);
    page_free(&page);
}

/* A long run is thinned to at most 521 frames, from t = 0 to the end. */
static void check_long_run(void)
{
    CHECK(run_shellf("'%s' report '%s' -t 2 --dt 0.0001 -o '%s'", bond_path, in_dir("rc.xml"),
                    in_dir("long.html")) == 0);
    Page page;
    if (page_read(in_dir("long.html"), &page) == 0) {
        CHECK_MSG(page.frames > 250 && page.frames <= 521, "%d frames", page.frames);
        CHECK_NEAR(page_value(&page, "t", 0, NULL, 0), 0, 0);
        CHECK_NEAR(page_value(&page, "t", -1, NULL, 0), 2, 1e-12);
        CHECK(json_length(json_at(page.data, 0)) == page.frames);
    }
    page_free(&page);
}

/* The model's name goes into the page escaped; a model without a port-Hamiltonian form says
 * why. */
static void check_escaping_and_no_ph(void)
{
    char *model = read_whole_file(th_path("tests/models/derivative_two_i.xml"), NULL);
    CHECK(model != NULL);
    if (!model) return;
    write_text(in_dir("a&b<c>.xml"), model);
    free(model);
    CHECK(run_shellf("'%s' report '%s' -t 1 -o '%s' 2>/dev/null", bond_path, in_dir("a&b<c>.xml"),
                    in_dir("odd.html")) == 0);
    Page page;
    if (page_read(in_dir("odd.html"), &page) == 0) {
        CHECK(strstr(page.html, "<h1>a&amp;b&lt;c&gt;</h1>") != NULL);
        CHECK(strstr(page.html, "a&b<c>") == NULL);
        CHECK(strstr(page.json, "\"a\\u0026b\\u003cc\\u003e\"") != NULL);
        CHECK(strstr(page.html, "no port-Hamiltonian form") != NULL);
        CHECK(strstr(page.html, "derivative causality") != NULL);
    }
    page_free(&page);
}

/* The text of <pre id="selftest"> in the dumped DOM, one check a line; NULL if none. */
static char *selftest_text(const char *dom)
{
    const char *start = dom ? strstr(dom, "<pre id=\"selftest\"") : NULL;
    if (!start || !(start = strchr(start, '>'))) return NULL;
    start++;
    const char *end = strstr(start, "</pre>");
    if (!end) return NULL;
    char *text = malloc((size_t)(end - start) + 1);
    memcpy(text, start, (size_t)(end - start));
    text[end - start] = '\0';
    return text;
}

static void check_in_browser(void)
{
    if (run_shellf("command -v chromium >/dev/null 2>&1") != 0) {
        fprintf(stderr, "  note: chromium not found: the browser test of bond report is skipped\n");
        return;
    }
    const char *page_path = in_dir("fig4.html");
    CHECK(run_shellf("'%s' report '%s' -t 30 -o '%s'", bond_path, th_path("graphs/fig4.xml"),
                    page_path) == 0);
    char absolute[1024];
    if (page_path[0] == '/') snprintf(absolute, sizeof absolute, "%s", page_path);
    else if (getcwd(absolute, 512)) snprintf(absolute + strlen(absolute), 500, "/%s", page_path);
    static const char flags[] =
        "--headless=new --no-sandbox --disable-gpu --disable-dev-shm-usage --no-first-run "
        "--hide-scrollbars --virtual-time-budget=5000";
    int dumped = run_shellf("timeout 60 chromium %s --user-data-dir='%s' --dump-dom "
                           "'file://%s#selftest' >'%s' 2>'%s'",
                           flags, in_dir("chromium-profile"), absolute, in_dir("dom.html"),
                           in_dir("chromium.err"));
    CHECK_MSG(dumped == 0, "chromium --dump-dom: exit %d (see %s)", dumped, in_dir("chromium.err"));
    char *dom = read_whole_file(in_dir("dom.html"), NULL);
    char *result = selftest_text(dom);
    CHECK_MSG(result != NULL, "the dumped page has no selftest element");
    if (result) {
        int lines = 0, failed = 0;
        const char *last = result;
        for (char *line = strtok(result, "\n"); line; line = strtok(NULL, "\n")) {
            lines++;
            last = line;
            if (strncmp(line, "ok", 2) != 0) failed = 1;
            CHECK_MSG(strncmp(line, "ok", 2) == 0, "selftest: %s", line);
        }
        CHECK_MSG(lines >= 8 && !failed && strcmp(last, "ok") == 0,
                  "selftest: %d lines, the last '%s'", lines, last);
    }
    free(result);
    free(dom);

    const char *png = th_path("build/tests/report.png");
    remove(png);
    run_shellf("mkdir -p '%s'", th_path("build/tests"));
    int shot = run_shellf("timeout 60 chromium %s --user-data-dir='%s' --screenshot='%s' "
                         "--window-size=1200,900 'file://%s#selftest' >/dev/null 2>>'%s'",
                         flags, in_dir("chromium-profile"), png, absolute, in_dir("chromium.err"));
    CHECK_MSG(shot == 0, "chromium --screenshot: exit %d", shot);
    FILE *file = fopen(png, "rb");
    unsigned char signature[8] = {0};
    size_t got = file ? fread(signature, 1, sizeof signature, file) : 0;
    if (file) fclose(file);
    static const unsigned char png_signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    CHECK_MSG(got == 8 && memcmp(signature, png_signature, 8) == 0, "%s is not a PNG", png);
}

void suite_report(void)
{
    bond_path = getenv("BG_BOND");
    if (!bond_path || !*bond_path || access(bond_path, X_OK) != 0) {
        th_fail(__FILE__, __LINE__, "BG_BOND is not an executable: run the tests with `make check`");
        return;
    }
    snprintf(work_dir, sizeof work_dir, "/tmp/bond-report-XXXXXX");
    if (!mkdtemp(work_dir)) {
        th_fail(__FILE__, __LINE__, "cannot make a temporary directory");
        return;
    }
    write_text(in_dir("rc.xml"), rc_model);
    with_sanitizer_env(1);
    check_usage();
    check_rc_page();
    check_long_run();
    check_escaping_and_no_ph();
    check_in_browser();
    with_sanitizer_env(0);
    if (run_shellf("rm -rf '%s'", work_dir) != 0) th_fail(__FILE__, __LINE__, "cannot remove %s", work_dir);
}
