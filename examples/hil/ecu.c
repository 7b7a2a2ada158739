/*
 * A brake ECU in C for `pdl plant --udp` (docs/hil.md), one file, no library but POSIX sockets.
 *
 *   cc -std=c99 -O2 -o ecu examples/hil/ecu.c
 *   pdl plant --udp 127.0.0.1:9870 &
 *   ./ecu 127.0.0.1 9870
 *
 * It speaks protocol version 1: a 24-byte header (magic "PDLH", version, kind, frame count,
 * sequence, simulation time) and CAN FD frames in SocketCAN's canfd_frame layout (id, length,
 * flags, two reserved bytes, 64 data bytes), every number little-endian, the signals as
 * docs/pdl-hil.dbc lays them out.
 *
 * The controller is PDL in a dozen lines: the motor is asked for the front demand up to its
 * peak torque (faded out below 20 km/h), and the inlet coil gets the current at which the valve
 * limits the pressure difference to what the motor's measured torque brakes, by the valve's
 * static law I = (A_s dp + F_0) / K_i with the default valve's constants. The outlet stays shut.
 * A real ECU would add what pdl's own does (docs/model.md §10.2); this one shows the protocol.
 */
#define _POSIX_C_SOURCE 200112L
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

enum { HEADER = 24, FRAME = 72, DATA = 8, KIND_HELLO = 1, KIND_SENSORS = 2, KIND_COMMAND = 3, KIND_END = 4 };

/* The default valve's static law and the car (pdl params): A_s (m^2), F_0 (N), K_i (N/A). */
static const double A_S = 5.875007247967009e-7, F_0 = 1.156, K_I = 13.15;
/* Front brake torque per wheel pressure (N.m/Pa), motor-to-wheel ratio, motor peak torque (N.m). */
static const double K_BRAKE = 3.5112e-4, RATIO = 7.959, T_PEAK = 150.0, I_CLOSE = 0.5;

static double get_f64(const uint8_t *p) { double v; memcpy(&v, p, 8); return v; }
static void put_f64(uint8_t *p, double v) { memcpy(p, &v, 8); }
static void put_u32(uint8_t *p, uint32_t v) { memcpy(p, &v, 4); }
static void put_u64(uint8_t *p, uint64_t v) { memcpy(p, &v, 8); }

/* The header of a datagram of `kind` with `frames` frames. */
static void header(uint8_t *b, uint8_t kind, uint8_t frames, uint64_t seq, double t_s) {
    memcpy(b, "PDLH", 4);
    b[4] = 1; b[5] = 0; /* version 1 */
    b[6] = kind;
    b[7] = frames;
    put_u64(b + 8, seq);
    put_f64(b + 16, t_s);
}

/* Frame `i` of a datagram: its id and length, flags CANFD_FDF; returns its data. */
static uint8_t *frame(uint8_t *b, int i, uint32_t id, uint8_t len) {
    uint8_t *f = b + HEADER + i * FRAME;
    memset(f, 0, FRAME);
    put_u32(f, id);
    f[4] = len;
    f[5] = 0x04;
    return f + DATA;
}

int main(int argc, char **argv) {
    const uint16_t one = 1;
    if (*(const uint8_t *)&one != 1) { fprintf(stderr, "ecu: this example assumes a little-endian host\n"); return 2; }
    if (argc != 3) { fprintf(stderr, "usage: ecu PLANT_IP PORT\n"); return 2; }
    struct sockaddr_in plant = {0};
    plant.sin_family = AF_INET;
    plant.sin_port = htons((uint16_t)atoi(argv[2]));
    if (inet_pton(AF_INET, argv[1], &plant.sin_addr) != 1) { fprintf(stderr, "ecu: bad address %s\n", argv[1]); return 2; }
    int s = socket(AF_INET, SOCK_DGRAM, 0);
    if (s < 0) { perror("socket"); return 1; }
    struct timeval tv = {0, 100000}; /* 100 ms: say hello again until the plant answers */
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);

    uint8_t rx[1024], tx[HEADER + 4 * FRAME];
    int connected = 0, silent = 0;
    long answered = 0;
    for (;;) {
        if (!connected) {
            header(tx, KIND_HELLO, 0, 0, 0.0);
            sendto(s, tx, HEADER, 0, (struct sockaddr *)&plant, sizeof plant);
        }
        ssize_t n = recv(s, rx, sizeof rx, 0);
        if (n < 0) {
            if (++silent > 300) { fprintf(stderr, "ecu: the plant is silent\n"); return 1; } /* 30 s */
            continue;
        }
        silent = 0;
        if (n < HEADER || memcmp(rx, "PDLH", 4) != 0 || rx[4] != 1) continue;
        if (rx[6] == KIND_END) break;
        if (rx[6] != KIND_SENSORS || rx[7] != 3 || n != HEADER + 3 * FRAME) continue;
        connected = 1;
        uint64_t seq; memcpy(&seq, rx + 8, 8);
        double t_s = get_f64(rx + 16);
        const uint8_t *pressures = rx + HEADER + DATA, *vehicle = rx + HEADER + 2 * FRAME + DATA;
        double pm = get_f64(pressures + 0);          /* pm_pa */
        double speed = get_f64(vehicle + 0);         /* vehicle_speed_m_s */
        double torque = get_f64(vehicle + 16);       /* motor_torque_nm */

        /* The controller. */
        double fade = (speed * 3.6 - 10.0) / 10.0;
        fade = fade < 0.0 ? 0.0 : fade > 1.0 ? 1.0 : fade;
        double demand = K_BRAKE * (pm > 0.0 ? pm : 0.0) / RATIO;
        double request = pm > 5e4 ? fade * (demand < T_PEAK ? demand : T_PEAK) : 0.0;
        double dp = torque * RATIO / K_BRAKE; /* the pressure the motor's torque brakes */
        double current = dp > 0.0 ? (A_S * dp + F_0) / K_I : 0.0;
        if (current > I_CLOSE) current = I_CLOSE;

        /* The command: inlet, outlet, motor, report. */
        header(tx, KIND_COMMAND, 4, seq, t_s);
        uint8_t *inlet = frame(tx, 0, 0x200, 48);
        put_f64(inlet + 0, current);            /* inlet_current_a; no edges */
        frame(tx, 1, 0x201, 20);                /* ECU_Outlet: shut, no edges */
        uint8_t *motor = frame(tx, 2, 0x202, 12);
        put_f64(motor + 0, request);            /* motor_torque_request_nm; pump off */
        uint8_t *report = frame(tx, 3, 0x203, 12);
        put_f64(report + 0, 0.0 / 0.0);         /* pw_estimate_pa: none */
        sendto(s, tx, sizeof tx, 0, (struct sockaddr *)&plant, sizeof plant);
        answered++;
    }
    fprintf(stderr, "ecu: %ld samples answered\n", answered);
    close(s);
    return 0;
}
