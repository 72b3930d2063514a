/* road_playback.c: the road playback of mr-suspension-cosim in C, the native twin of
 * src/road_fmu/road_playback.py and src/road_fmu/table.py. Same look-up, same numbers.
 *
 * The FMU carries the profile as resources/road.csv (the format cosim.car.road.RoadProfile
 * writes: "# key: value" lines, the header time,road_FL,road_FR,road_RL,road_RR in any
 * order of the tracks, one row per sample). The outputs road_FL .. road_RR [m] are the
 * profile at the current communication point: after fmi2DoStep(t, h) at t + h, after
 * initialisation at the start time; linear interpolation between rows, a time within SNAP
 * of a sample interval from a row giving that row exactly. A step that ends after the
 * profile is refused (fmi2Discard) with the Python twin's message; the outputs keep their
 * values.
 *
 * A model of mr_model.h: no FMI symbol here. The table is read once, at instantiation,
 * into memory from the host's allocator; it is not part of the FMU state.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mr_variables.h"

#define SNAP 1e-6
#define N_TRACKS 4
#define LINE_MAX_CHARS 4096

static const char *const TRACKS[N_TRACKS] = {"road_FL", "road_FR", "road_RL", "road_RR"};

typedef struct {
    size_t n;
    double *times;  /* n times [s], strictly increasing */
    double *rows;   /* n x 4 values [m], in TRACKS order */
} road_table;

typedef struct {
    double y[N_TRACKS];  /* the outputs at the current communication point */
} road_state;

const size_t mr_model_state_size = sizeof(road_state);

/* ------------------------------------------------------------------------------------- */

static char *trim(char *s) {
    char *end;
    while (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n') s++;
    end = s + strlen(s);
    while (end > s && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '\r' || end[-1] == '\n'))
        *--end = '\0';
    return s;
}

/* splits s at commas in place; returns the number of fields (at most max) */
static int split(char *s, char *fields[], int max) {
    int n = 0;
    char *p = s;
    while (n < max) {
        char *comma = strchr(p, ',');
        fields[n++] = trim(p);
        if (comma == NULL) break;
        *comma = '\0';
        p = comma + 1;
    }
    return n;
}

static int grow(mr_instance *m, road_table *t, size_t *capacity) {
    size_t cap = *capacity ? 2 * *capacity : 4096;
    double *times = (double *)mr_alloc(m, cap * sizeof(double));
    double *rows = (double *)mr_alloc(m, cap * N_TRACKS * sizeof(double));
    if (times == NULL || rows == NULL) {
        mr_free(m, times);
        mr_free(m, rows);
        return 0;
    }
    if (t->n > 0) {
        memcpy(times, t->times, t->n * sizeof(double));
        memcpy(rows, t->rows, t->n * N_TRACKS * sizeof(double));
    }
    mr_free(m, t->times);
    mr_free(m, t->rows);
    t->times = times;
    t->rows = rows;
    *capacity = cap;
    return 1;
}

static void free_table(mr_instance *m, road_table *t) {
    if (t == NULL) return;
    mr_free(m, t->times);
    mr_free(m, t->rows);
    mr_free(m, t);
}

/* reads road.csv as road_fmu.table.read_table does, with its messages */
static road_table *read_table(mr_instance *m, const char *path) {
    FILE *f = fopen(path, "r");
    road_table *t;
    char line[LINE_MAX_CHARS];
    char *fields[N_TRACKS + 2];
    int order[N_TRACKS], have_header = 0, n_header = 0, k, j;
    size_t capacity = 0;
    long lineno = 0;
    char a[32], b[32];
    if (f == NULL) {
        mr_log(m, MR_ERROR, "%s: cannot be read (%s)", path, strerror(errno));
        return NULL;
    }
    t = (road_table *)mr_alloc(m, sizeof(road_table));
    if (t == NULL) {
        fclose(f);
        return NULL;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        char *text;
        lineno++;
        if (strchr(line, '\n') == NULL && !feof(f)) {
            mr_log(m, MR_ERROR, "%s, line %ld: longer than %d characters", path, lineno,
                   LINE_MAX_CHARS - 1);
            goto fail;
        }
        text = trim(line);
        if (*text == '\0' || *text == '#') continue;
        if (!have_header) {
            n_header = split(text, fields, N_TRACKS + 2);
            if (n_header != N_TRACKS + 1 || strcmp(fields[0], "time") != 0) goto bad_header;
            for (k = 0; k < N_TRACKS; k++) {
                order[k] = -1;
                for (j = 1; j <= N_TRACKS; j++)
                    if (strcmp(fields[j], TRACKS[k]) == 0) order[k] = j;
                if (order[k] < 0) goto bad_header;
            }
            have_header = 1;
            continue;
        }
        {
            double values[N_TRACKS + 1];
            int n = split(text, fields, N_TRACKS + 2);
            if (n != n_header) {
                mr_log(m, MR_ERROR, "%s, line %ld: %d fields but the header has %d", path,
                       lineno, n, n_header);
                goto fail;
            }
            for (j = 0; j < n; j++) {
                char *end;
                values[j] = strtod(fields[j], &end);
                if (end == fields[j] || *end != '\0') {
                    mr_log(m, MR_ERROR, "%s, line %ld: a value is not a number: %s", path,
                           lineno, fields[j]);
                    goto fail;
                }
                if (!isfinite(values[j])) {
                    mr_log(m, MR_ERROR, "%s, line %ld: a value is not finite: %s", path,
                           lineno, fields[j]);
                    goto fail;
                }
            }
            if (t->n == capacity && !grow(m, t, &capacity)) {
                mr_log(m, MR_ERROR, "%s: out of memory at line %ld", path, lineno);
                goto fail;
            }
            if (t->n > 0 && !(values[0] > t->times[t->n - 1])) {
                mr_log(m, MR_ERROR, "road table: time must increase strictly but %s s follows "
                       "%s s (row %lu)", mr_repr(a, values[0]), mr_repr(b, t->times[t->n - 1]),
                       (unsigned long)(t->n + 1));
                goto fail;
            }
            t->times[t->n] = values[0];
            for (k = 0; k < N_TRACKS; k++) t->rows[t->n * N_TRACKS + k] = values[order[k]];
            t->n++;
        }
    }
    fclose(f);
    if (!have_header) {
        mr_log(m, MR_ERROR, "%s: no header line (time,road_FL,road_FR,road_RL,road_RR)", path);
        free_table(m, t);
        return NULL;
    }
    if (t->n < 2) {
        mr_log(m, MR_ERROR, "a road table needs at least 2 rows of (time, 4 tracks); got %lu",
               (unsigned long)t->n);
        free_table(m, t);
        return NULL;
    }
    return t;
bad_header:
    mr_log(m, MR_ERROR, "%s, line %ld: the header must be time and road_FL, road_FR, road_RL, "
           "road_RR", path, lineno);
fail:
    fclose(f);
    free_table(m, t);
    return NULL;
}

/* road_fmu.table.RoadTable.value_at: the four values at time x into y; 0 if x is outside
 * the table (logged) */
static int value_at(mr_instance *m, double x, double y[N_TRACKS]) {
    const road_table *t = (const road_table *)m->data;
    const double *times = t->times;
    const size_t n = t->n;
    const double first = times[1] - times[0], last = times[n - 1] - times[n - 2];
    size_t lo, hi, i;
    double w;
    int k;
    char a[32], b[32];
    if (!isfinite(x)) {
        mr_log(m, MR_ERROR, "road time must be finite but was %s", mr_repr(a, x));
        return 0;
    }
    if (x <= times[0] + SNAP * first) {
        if (x < times[0] - SNAP * first) {
            mr_log(m, MR_ERROR, "t = %s s is before the start of the road profile (%s s)",
                   mr_repr(a, x), mr_repr(b, times[0]));
            return 0;
        }
        memcpy(y, t->rows, N_TRACKS * sizeof(double));
        return 1;
    }
    if (x >= times[n - 1] - SNAP * last) {
        if (x > times[n - 1] + SNAP * last) {
            mr_log(m, MR_ERROR, "t = %s s is after the end of the road profile (%s s); build "
                   "the road FMU with a longer profile or stop the run earlier", mr_repr(a, x),
                   mr_repr(b, times[n - 1]));
            return 0;
        }
        memcpy(y, t->rows + (n - 1) * N_TRACKS, N_TRACKS * sizeof(double));
        return 1;
    }
    /* bisect_right(times, x) - 1, limited to [0, n - 2] */
    lo = 0;
    hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (x < times[mid]) hi = mid;
        else lo = mid + 1;
    }
    i = lo > 0 ? lo - 1 : 0;
    if (i > n - 2) i = n - 2;
    w = (x - times[i]) / (times[i + 1] - times[i]);
    if (w <= SNAP) {
        memcpy(y, t->rows + i * N_TRACKS, N_TRACKS * sizeof(double));
    } else if (w >= 1.0 - SNAP) {
        memcpy(y, t->rows + (i + 1) * N_TRACKS, N_TRACKS * sizeof(double));
    } else {
        for (k = 0; k < N_TRACKS; k++)
            y[k] = t->rows[i * N_TRACKS + k] * (1.0 - w) + t->rows[(i + 1) * N_TRACKS + k] * w;
    }
    return 1;
}

/* ------------------------------------------------------------------------------------- */

mr_status mr_model_instantiate(mr_instance *m, const char *resource_dir) {
    char path[4096];
    if (resource_dir == NULL) {
        mr_log(m, MR_ERROR, "RoadPlayback needs its resources folder (resources/road.csv) but "
               "the host gave no file URI as fmuResourceLocation");
        return MR_ERROR;
    }
    if (strlen(resource_dir) + sizeof "/road.csv" > sizeof path) {
        mr_log(m, MR_ERROR, "the resources path is too long: %s", resource_dir);
        return MR_ERROR;
    }
    strcpy(path, resource_dir);
    if (path[0] != '\0' && path[strlen(path) - 1] != '/') strcat(path, "/");
    strcat(path, "road.csv");
    m->data = read_table(m, path);
    return m->data == NULL ? MR_ERROR : MR_OK;
}

void mr_model_free(mr_instance *m) {
    free_table(m, (road_table *)m->data);
    m->data = NULL;
}

void mr_model_reset(mr_instance *m) {
    road_state *s = (road_state *)m->state;
    if (m->data != NULL) memcpy(s->y, ((const road_table *)m->data)->rows, sizeof s->y);
}

static mr_status move_to(mr_instance *m, double x) {
    road_state *s = (road_state *)m->state;
    return value_at(m, x, s->y) ? MR_OK : MR_ERROR;
}

mr_status mr_model_exit_initialization(mr_instance *m) {
    return move_to(m, m->start_time);
}

mr_status mr_model_do_step(mr_instance *m, double t, double h) {
    return move_to(m, t + h) == MR_OK ? MR_OK : MR_DISCARD;
}

mr_status mr_model_outputs(mr_instance *m) {
    road_state *s = (road_state *)m->state;
    int k;
    if (m->phase == MR_INITIALISING && move_to(m, m->start_time) != MR_OK) return MR_ERROR;
    for (k = 0; k < N_TRACKS; k++) m->v[VR_road_FL + k] = s->y[k];
    return MR_OK;
}
