/* The flight side of the closed loop: see flight_ctl.c for the frames. */
#ifndef ELSYNC_FLIGHT_CTL_H
#define ELSYNC_FLIGHT_CTL_H

#define FLIGHT_MAGIC 20622
#define FLIGHT_VERSION 1
#define FLIGHT_HELLO 8
#define FLIGHT_E_CONFIG 100
#ifndef FLIGHT_MAX_AGENTS
#define FLIGHT_MAX_AGENTS 16
#endif

#ifdef FLIGHT_REAL_FLOAT
typedef float flight_real;
#else
typedef double flight_real;
#endif

int flight_hello(flight_real *hello);
int flight_config_size(int n_agents, const flight_real *roles);
int flight_configure(const flight_real *cfg, int size);
int flight_agents(void);
int flight_is_leader(int position);
int flight_measurement_size(void);
int flight_response_size(void);
int flight_period(const flight_real *meas, flight_real *resp);
/* -DFLIGHT_EXEC only: a period is due for every agent (the board's rate timer); overruns. */
void flight_timer_tick(void);
unsigned long flight_overruns(void);

#endif
