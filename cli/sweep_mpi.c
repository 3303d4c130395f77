/* sweep_mpi.c: bond sweep on MPI ranks, in bond-mpi only (the same program as bond, with this
 * file linked in by mpicc: `mpirun -np N bond-mpi sweep ...`).
 *
 * Rank 0 hands out the runs one at a time, to whichever rank asks next, and writes the table:
 * a long run holds up only the rank that has it. Every other rank loads the model itself and
 * runs what it is given. A message from a worker is its last run's row (none at first), which
 * is its request for the next; rank 0 answers with a run's index, or -1: no more.
 *
 *   worker -> 0, TAG_ROW:   int64 index (-1: none yet, -2: the worker cannot start), int32 ok,
 *                           then the row (or the reason), NUL-terminated
 *   0 -> worker, TAG_RUN:   int64 index (-1: stop) */
#include <mpi.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "sweep.h"

enum { TAG_ROW = 1, TAG_RUN = 2, HEAD = 12 };

static void finalize(void)
{
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
}

static void ensure_init(void)
{
    int initialized = 0;
    MPI_Initialized(&initialized);
    if (initialized) return;
    int provided;
    MPI_Init_thread(NULL, NULL, MPI_THREAD_FUNNELED, &provided);
    atexit(finalize);
}

static int mpi_rank(void)
{
    ensure_init();
    int rank = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    return rank;
}

static int mpi_size(void)
{
    ensure_init();
    int size = 1;
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    return size;
}

/* Sends index, ok and text to rank 0. */
static int send_row(int64_t index, int32_t ok, const char *text)
{
    size_t length = strlen(text) + 1;
    char *message = malloc(HEAD + length);
    if (!message) return -1;
    memcpy(message, &index, 8);
    memcpy(message + 8, &ok, 4);
    memcpy(message + HEAD, text, length);
    int status = MPI_Send(message, (int)(HEAD + length), MPI_BYTE, 0, TAG_ROW, MPI_COMM_WORLD);
    free(message);
    return status == MPI_SUCCESS ? 0 : -1;
}

static int work(SweepSchedule *schedule)
{
    const SweepSetup *setup = schedule->setup;
    char why[512];
    SweepWorker *worker = sweep_worker_new(setup, 0, why, sizeof why);
    double *metrics = calloc((size_t)setup->n_metrics + 1, sizeof(double));
    if (!worker || !metrics) {
        if (worker) snprintf(why, sizeof why, "out of memory");
        send_row(-2, 0, why);
        int64_t index;
        MPI_Recv(&index, 1, MPI_INT64_T, 0, TAG_RUN, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        sweep_worker_free(worker);
        free(metrics);
        snprintf(schedule->why, sizeof schedule->why, "%s", why);
        return -1;
    }
    int status = send_row(-1, 0, "");
    while (status == 0) {
        int64_t index;
        if (MPI_Recv(&index, 1, MPI_INT64_T, 0, TAG_RUN, MPI_COMM_WORLD, MPI_STATUS_IGNORE) !=
            MPI_SUCCESS) {
            status = -1;
            break;
        }
        if (index < 0) break;
        SweepResult result = {.metrics = metrics};
        char *row = NULL;
        if (sweep_worker_run(worker, (long)index, &result) < 0 ||
            !(row = sweep_format_row(setup, (long)index, &result))) {
            free(result.error);
            send_row(-2, 0, "out of memory");
            snprintf(schedule->why, sizeof schedule->why, "out of memory");
            status = -1;
            /* rank 0 answers with a stop */
            MPI_Recv(&index, 1, MPI_INT64_T, 0, TAG_RUN, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            break;
        }
        free(result.error);
        status = send_row(index, result.ok, row);
        free(row);
    }
    free(metrics);
    sweep_worker_free(worker);
    return status;
}

static int lead(SweepSchedule *schedule, int size)
{
    const SweepSetup *setup = schedule->setup;
    long n_runs = setup->plan->n_runs, next = 0;
    int working = size - 1, stopping = 0, status = 0;
    while (working > 0) {
        MPI_Status probe;
        int length = 0;
        if (MPI_Probe(MPI_ANY_SOURCE, TAG_ROW, MPI_COMM_WORLD, &probe) != MPI_SUCCESS) return -1;
        MPI_Get_count(&probe, MPI_BYTE, &length);
        char *message = malloc((size_t)length + 1);
        if (!message) return -1; /* the workers wait: mpirun ends them with rank 0's exit */
        MPI_Recv(message, length, MPI_BYTE, probe.MPI_SOURCE, TAG_ROW, MPI_COMM_WORLD,
                 MPI_STATUS_IGNORE);
        message[length] = '\0';
        int64_t index;
        int32_t ok;
        memcpy(&index, message, 8);
        memcpy(&ok, message + 8, 4);
        if (index == -2 && !stopping) {
            snprintf(schedule->why, sizeof schedule->why, "rank %d: %s", probe.MPI_SOURCE,
                     message + HEAD);
            stopping = 1;
            status = -1;
        } else if (index >= 0 && index < n_runs && !stopping) {
            char *row = strdup(message + HEAD);
            if (schedule->deliver(schedule->user, (long)index, row, ok) < 0) {
                snprintf(schedule->why, sizeof schedule->why, "the table cannot be written");
                stopping = 1;
                status = -1;
            }
        }
        free(message);
        while (!stopping && next < n_runs && schedule->skip && schedule->skip[next]) next++;
        int64_t answer = !stopping && next < n_runs ? next++ : -1;
        MPI_Send(&answer, 1, MPI_INT64_T, probe.MPI_SOURCE, TAG_RUN, MPI_COMM_WORLD);
        if (answer < 0) working--;
    }
    return status;
}

static int mpi_distribute(SweepSchedule *schedule)
{
    int size = mpi_size();
    return mpi_rank() == 0 ? lead(schedule, size) : work(schedule);
}

static const SweepMpi mpi = {mpi_rank, mpi_size, mpi_distribute};

/* Before main: bond-mpi's sweep runs on MPI. */
__attribute__((constructor)) static void install(void)
{
    sweep_mpi = &mpi;
}
