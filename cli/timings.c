/* --timings (each stage's wall time and the peak memory at its end) and what the end of the
 * process frees. */
#if defined(__GLIBC__) || defined(__linux__)
#include <malloc.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli.h"

double cli_now_seconds(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + (double)now.tv_nsec * 1e-9;
}

static const char *const stage_names[CLI_N_STAGES] = {
    "load", "causality", "equations", "compile", "simulate", "output", "free"};
static int timings_on;
static double stage_seconds[CLI_N_STAGES];
static char stage_reached[CLI_N_STAGES];
static long stage_peak_kib[CLI_N_STAGES];

void cli_timings_enable(void)
{
    timings_on = 1;
}

/* The process's peak resident size so far (VmHWM), in KiB; 0 where /proc is not there. */
static long peak_rss_kib(void)
{
    FILE *status = fopen("/proc/self/status", "r");
    if (!status) return 0;
    char line[256];
    long kib = 0;
    while (fgets(line, sizeof line, status))
        if (strncmp(line, "VmHWM:", 6) == 0) {
            kib = strtol(line + 6, NULL, 10);
            break;
        }
    fclose(status);
    return kib;
}

void cli_timing_add(CliStage stage, double seconds)
{
    stage_seconds[stage] += seconds;
    stage_reached[stage] = 1;
    if (timings_on) stage_peak_kib[stage] = peak_rss_kib();
}

double cli_stage_done(CliStage stage, double started)
{
    double now = cli_now_seconds();
    cli_timing_add(stage, now - started);
    return now;
}

void cli_print_timings(double main_started)
{
    if (!timings_on) return;
    for (int stage = 0; stage < CLI_N_STAGES; stage++)
        if (stage_reached[stage])
            fprintf(stderr, "timing %s %.6f s\n", stage_names[stage], stage_seconds[stage]);
    fprintf(stderr, "timing total %.6f s\n", cli_now_seconds() - main_started);
    /* Peak memory at the end of each stage: which stage raised it. */
    for (int stage = 0; stage < CLI_N_STAGES; stage++)
        if (stage_reached[stage] && stage_peak_kib[stage] > 0)
            fprintf(stderr, "memory %s peak %.1f MiB\n", stage_names[stage],
                    (double)stage_peak_kib[stage] / 1024.0);
}

/* Whether the CLI frees its graph, system and model before it exits. It does not by default:
 * the exit frees them at once, while freeing 10^6 objects one by one takes seconds. It does
 * under the sanitizers and valgrind, and with BG_FREE_AT_EXIT=1, so that leak checkers see
 * every allocation freed. */
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define BG_ALWAYS_FREE 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define BG_ALWAYS_FREE 1
#endif

/* Each stage frees its working arrays, but glibc keeps freed heap memory for the process;
 * handing it back between stages keeps a big model's peak to what the stages hold. */
void cli_release_free_memory(void)
{
#if defined(__GLIBC__)
    malloc_trim(0);
#endif
}

int cli_free_at_exit(void)
{
#ifdef BG_ALWAYS_FREE
    return 1;
#else
    const char *env = getenv("BG_FREE_AT_EXIT");
    if (env && *env && strcmp(env, "0") != 0) return 1;
    const char *preload = getenv("LD_PRELOAD"); /* valgrind preloads its vgpreload_*.so */
    return preload && strstr(preload, "vgpreload") != NULL;
#endif
}
