/* The Shockbench ECU firmware on a host, without Python: candump -L lines in (a file or
 * stdin), the ECU's frames out as candump -L lines on stdout, each stamped with the log time
 * of the frame that made the ECU send it, which is what `shockbench replay` logs
 * (tests/test_c_example.py requires the same frames, bytes and times as the replay's
 * streaming engine). The counters go to stderr at the end.
 *
 * Build, from the repository root (the calibration and the frames' code are generated):
 *
 *   mkdir -p gen
 *   shockbench calibrate -o /dev/null --c-header gen/shockbench_calibration.h
 *   shockbench dbc --c-source gen
 *   cc -std=c99 -O2 -I c -I gen -o candump_ecu c/examples/candump_ecu.c
 *   ./candump_ecu drive.log > ecu.log
 *
 * On an MCU the loop keeps this shape: every received frame of the ECU's input ids goes to
 * sb_node_on_frame, a receive timeout of IDLE_FLUSH_US calls sb_node_on_idle, the node's
 * frames leave through its send callback, and persist writes the event memory
 * (sb_nvm_store_words) to non-volatile storage. Here the memory is not kept.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shockbench_calibration.h"
#include "shockbench.h"
#include "shockbench_e2e_ids.h"
#include "shockbench_core.h"
#include "shockbench_node.h"
#include "shockbench.c"

#define IDLE_FLUSH_S 0.2 /* tools/cmd_ecu.py IDLE_FLUSH_S: the live ECU's receive timeout */
#define CAN_ERR_FLAG 0x20000000UL /* linux/can.h: an error frame's id */
#define LINE_MAX_CHARS 512

typedef struct {
    char now_text[64]; /* the log time of the newest frame, as the input wrote it */
    unsigned long frames_out;
} host_t;

static void send_frame(void *ctx, const sb_frame_t *f) {
    host_t *h = (host_t *)ctx;
    int k;
    printf("(%s) can0 %03lX#", h->now_text, (unsigned long)f->id);
    for (k = 0; k < f->len; k++) printf("%02X", f->data[k]);
    putchar('\n');
    h->frames_out++;
}

static int is_input_id(uint32_t id) {
    return id == SHOCKBENCH_ACCEL_FL_FRAME_ID || id == SHOCKBENCH_ACCEL_FR_FRAME_ID
        || id == SHOCKBENCH_ACCEL_RL_FRAME_ID || id == SHOCKBENCH_ACCEL_RR_FRAME_ID
        || id == SHOCKBENCH_RIDE_HEIGHT_FRAME_ID || id == SHOCKBENCH_VEHICLE_SPEED_FRAME_ID
        || id == SHOCKBENCH_OPERATION_CYCLE_FRAME_ID;
}

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* One candump -L line: "(time) iface id#data [T|R]", "id#R[len]" for a remote frame; 0 if
 * it cannot be read (a CAN FD "id##..." frame included; an odd number of data digits too,
 * which python-can's reader takes as a last half byte). `ts_text` gets the time as
 * written. */
static int parse_line(const char *line, double *ts, char *ts_text, size_t ts_cap,
                      sb_frame_t *f) {
    const char *p = line, *close, *hash;
    char *end;
    unsigned long id = 0;
    int digits = 0, k;
    while (*p == ' ' || *p == '\t') p++;
    if (*p != '(') return 0;
    close = strchr(p, ')');
    if (!close || (size_t)(close - p - 1) >= ts_cap) return 0;
    memcpy(ts_text, p + 1, (size_t)(close - p - 1));
    ts_text[close - p - 1] = '\0';
    *ts = strtod(ts_text, &end);
    if (end == ts_text || *end != '\0') return 0;
    p = close + 1;
    while (*p == ' ' || *p == '\t') p++;
    while (*p && *p != ' ' && *p != '\t') p++; /* the interface */
    while (*p == ' ' || *p == '\t') p++;
    hash = strchr(p, '#');
    if (!hash || hash == p) return 0;
    for (; p < hash; p++, digits++) {
        int v = hex_value(*p);
        if (v < 0 || digits >= 8) return 0;
        id = (id << 4) | (unsigned long)v;
    }
    memset(f, 0, sizeof *f);
    if (digits > 3) f->flags |= SB_FRAME_EXTENDED; /* candump writes 29-bit ids as 8 digits */
    if ((f->flags & SB_FRAME_EXTENDED) && (id & CAN_ERR_FLAG)) f->flags |= SB_FRAME_ERROR;
    f->id = (uint32_t)(id & 0x1FFFFFFFUL);
    p = hash + 1;
    if (*p == '#') return 0; /* CAN FD */
    if (*p == 'R' || *p == 'r') {
        f->flags |= SB_FRAME_REMOTE;
        f->len = (uint8_t)(hex_value(p[1]) > 0 && hex_value(p[1]) <= 8 ? hex_value(p[1]) : 0);
        return 1;
    }
    for (k = 0; k < 8 && hex_value(p[0]) >= 0 && hex_value(p[1]) >= 0; k++, p += 2) {
        f->data[k] = (uint8_t)(hex_value(p[0]) * 16 + hex_value(p[1]));
    }
    while (*p == ' ' || *p == '\t') p++;
    if ((*p == 'T' || *p == 't' || *p == 'R' || *p == 'r') && p[-1] != '#' && p[-1] != ' ')
        return 0; /* "T" or "R" must stand apart from the data */
    if (*p == 'T' || *p == 't' || *p == 'R' || *p == 'r') p++; /* candump's direction */
    while (*p == '\r' || *p == '\n' || *p == ' ' || *p == '\t') p++;
    if (*p != '\0') return 0; /* an odd digit, more than 8 bytes, or text */
    f->len = (uint8_t)k;
    return 1;
}

int main(int argc, char **argv) {
    static sb_core_t core;
    static sb_node_t node;
    static const uint8_t fitted[SB_EST_CORNERS] = {1, 1, 1, 1};
    host_t host;
    FILE *in = stdin;
    char line[LINE_MAX_CHARS], ts_text[64];
    double ts, now = 0.0, last_rx = 0.0;
    int have_now = 0, have_rx = 0, rc, k;
    unsigned long lineno = 0, bad = 0, first_bad = 0, fed = 0;
    sb_frame_t f;

    if (argc > 2 || (argc == 2 && argv[1][0] == '-' && argv[1][1] != '\0')) {
        fprintf(stderr, "usage: %s [CANDUMP.log]  (candump -L lines; stdin without a file)\n",
                argv[0]);
        return 2;
    }
    if (argc == 2 && strcmp(argv[1], "-") != 0) {
        in = fopen(argv[1], "r");
        if (!in) {
            perror(argv[1]);
            return 2;
        }
    }
    memset(&host, 0, sizeof host);
    strcpy(host.now_text, "0.000000");
    rc = sb_core_init(&core, &SHOCKBENCH_CALIBRATION, fitted);
    if (rc != 0) {
        fprintf(stderr, "the calibration was refused (sb_core_init %d)\n", rc);
        return 2;
    }
    sb_node_init(&node, &core, send_frame, 0, &host);
    while (fgets(line, sizeof line, in)) {
        lineno++;
        if (strchr(line, '\n') == 0 && !feof(in)) { /* longer than any candump line */
            int c;
            while ((c = fgetc(in)) != EOF && c != '\n') {}
            bad++;
            if (!first_bad) first_bad = lineno;
            continue;
        }
        for (k = 0; line[k] == ' ' || line[k] == '\t' || line[k] == '\r' || line[k] == '\n';)
            k++;
        if (line[k] == '\0') continue; /* a blank line */
        if (!parse_line(line, &ts, ts_text, sizeof ts_text, &f)) {
            bad++;
            if (!first_bad) first_bad = lineno;
            continue;
        }
        if (!have_now || ts > now) { /* the log time: the newest frame's */
            now = ts;
            have_now = 1;
            strcpy(host.now_text, ts_text);
        }
        if (f.flags & SB_FRAME_ERROR) continue;
        if ((f.flags & SB_FRAME_EXTENDED) || !is_input_id(f.id)) continue;
        if (have_rx && ts - last_rx > IDLE_FLUSH_S) sb_node_on_idle(&node);
        if (!have_rx || ts > last_rx) last_rx = ts;
        have_rx = 1;
        fed++;
        sb_node_on_frame(&node, &f);
    }
    if (in != stdin) fclose(in);
    sb_node_finish(&node);
    fprintf(stderr, "candump_ecu: %lu lines, %lu frames to the node, %lu malformed lines",
            lineno, fed, bad);
    if (first_bad) fprintf(stderr, " (first: line %lu)", first_bad);
    fprintf(stderr, "; %lu ticks, %lu frames sent; refused: %lu not data, %lu length, %lu CRC, "
            "%lu counter; %lu late, %lu duplicate samples, %lu resyncs\n",
            (unsigned long)node.ticks, host.frames_out,
            (unsigned long)node.errors[SB_NODE_ERR_NOT_DATA],
            (unsigned long)node.errors[SB_NODE_ERR_LENGTH],
            (unsigned long)node.errors[SB_NODE_ERR_CRC],
            (unsigned long)node.errors[SB_NODE_ERR_COUNTER], (unsigned long)node.late_frames,
            (unsigned long)node.duplicate_frames, (unsigned long)node.resyncs);
    return 0;
}
