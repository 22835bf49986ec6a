#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <time.h>

#include "hexa_hal.h"

static double seconds(clockid_t clock)
{
    struct timespec ts;

    (void)clock_gettime(clock, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

double hexa_hal_monotonic(void)
{
    return seconds(CLOCK_MONOTONIC);
}

double hexa_hal_wall(void)
{
    return seconds(CLOCK_REALTIME);
}

void hexa_hal_sleep_until(double monotonic)
{
    struct timespec ts;
    double whole = floor(monotonic);

    ts.tv_sec = (time_t)whole;
    ts.tv_nsec = (long)((monotonic - whole) * 1e9);
    if (ts.tv_nsec >= 1000000000L) {
        ts.tv_sec += 1;
        ts.tv_nsec -= 1000000000L;
    }
    (void)clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
}
