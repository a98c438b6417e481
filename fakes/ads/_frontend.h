/* Shared by the native front end's two halves: _frontend.c (the module, Front) and
 * _frontend_link.c (Link, the per-connection pump). See _frontend.c for what they do. */
#ifndef CELLCTL_FRONTEND_H
#define CELLCTL_FRONTEND_H
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>

#define TCP_HEADER 6
#define AMS_HEADER 32
#define PORT_PLC 851
#define CMD_READ 2
#define CMD_READ_WRITE 9
#define FLAG_RESPONSE 0x0001
#define FLAGS_RESPONSE 0x0005
#define IG_VALBYHND 0xF005
#define IG_SUMUP_READ 0xF080
#define MAX_SUM 500
#define MAX_ANSWER (8u * 1024u * 1024u)
#define RECV_BYTES (64 * 1024)

static inline uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t rd32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void wr32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

static inline int is_memory_group(uint32_t ig) { return ig == 0x4040 || ig == 0xF020 || ig == 0xF030; }

static inline int64_t monotonic_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static inline uint32_t mix(uint32_t a, uint32_t b, uint32_t c) {
    uint64_t h = (uint64_t)a * 0x9E3779B97F4A7C15ull;
    h ^= ((uint64_t)b + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull;
    h ^= ((uint64_t)c + 0x94D049BB133111EBull) * 0x94D049BB133111EBull;
    return (uint32_t)(h ^ (h >> 29) ^ (h >> 47));
}

/* --- Front ----------------------------------------------------------------------------- */

typedef struct {
    uint32_t ig, io, len, off;
    uint8_t valid;
    uint64_t hits;
} Slot;

typedef struct {
    PyObject_HEAD
    pthread_mutex_t mu;
    uint8_t net_id[6];
    int enabled;
    uint64_t routes_version;
    Slot *slots;
    uint32_t nslots;
    uint32_t *table; /* slot index + 1, 0 empty; open addressing, power-of-two size */
    uint32_t tmask;
    uint8_t *snap;
    size_t snap_len;
    unsigned long long served;
    /* Polling (see _frontend_link.c, poll_next): the window, whether a link polls now (at
     * most one at a time), and counters. Atomics, not under mu. */
    int64_t poll_ns;
    int polling;
    unsigned long long polls, poll_hits;
} Front;

extern PyTypeObject FrontType;
extern PyTypeObject LinkType;
extern PyTypeObject WatchType;

/* The slot of (ig, io, len), or NULL; the caller holds f->mu. */
Slot *front_find(Front *f, uint32_t ig, uint32_t io, uint32_t len);

#endif
