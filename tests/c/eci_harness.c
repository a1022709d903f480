/* The generated ECI interface of spacecraft driven as the ECI application would drive it (table
 * load and validation, then one ECI_STEP_FCN per scheduler tick with the measurement message
 * filled), against stub cFE and ECI types: eci_interface.h must compile as the ECI spec lays it
 * out, the table validation must refuse an out-of-range table with its event, and each tick's
 * torque message must be the library's leader_step bit for bit. Built with -DECI_GOLDEN (and
 * -DSPACECRAFT_ECI_FOLLOWER for a follower application, SPACECRAFT_ECI_DT the role's suite period),
 * it replays the golden-vector suite instead (spacecraft_fsw_vectors.h): every tick's torque
 * message and status telemetry bit for bit, EXIT_SAFE_MODE sent after a refused period.
 * Build with -fsanitize=address,undefined; prints "eci-harness ok <checks>". */
#include <stdio.h>
#include <string.h>
#include "cfe.h"

/* ECI's own types, as its application defines them before including eci_interface.h. */
typedef struct { uint32 mid; void *mptr; uint32 siz; void *qptr; int32_t *sendMsg; } ECI_Msg_t;
typedef struct {
  void *tblptr; const char *tblname; const char *tbldesc; const char *tblfilename; uint32 tblsize;
  CFE_TBL_CallbackFuncPtr_t tblvalfunc;
} ECI_Tbl_t;
typedef struct {
  int32 numDataItems; int32 eventID; int32 eventType; int32 eventMask; int32_t *flag;
  const char *eventMsg; const char *loc; void *data1; void *data2; void *data3; void *data4;
  void *data5;
} ECI_Evs_t;
typedef struct { int32 id; int32_t *flag; } ECI_Fdc_t;

#include "eci_interface.h"

static int checks = 0, failures = 0;
#define CHECK(c)                                                                 \
  do {                                                                           \
    ++checks;                                                                    \
    if (!(c)) {                                                                  \
      ++failures;                                                                \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #c);      \
    }                                                                            \
  } while (0)

#ifndef ECI_GOLDEN
static void table(spacecraft_fsw_params_t *p) {
  int i;
  memset(p, 0, sizeof *p);
  p->value[SPACECRAFT_FSW_P_K_P] = 50;
  p->value[SPACECRAFT_FSW_P_K_V] = 10;
  p->value[SPACECRAFT_FSW_P_Q] = 10;
  p->value[SPACECRAFT_FSW_P_S] = 1;
  for (i = 0; i < SPACECRAFT_NQ; ++i) {
    p->value[SPACECRAFT_FSW_P_LAMBDA + i] = 1;
    p->value[SPACECRAFT_FSW_P_TAU_MAX + i] = 1;
    p->value[SPACECRAFT_FSW_P_DELTA + i] = (spacecraft_real)0.1;
  }
  p->value[SPACECRAFT_FSW_P_MU] = 1;
  p->value[SPACECRAFT_FSW_P_M_MIN] = (spacecraft_real)0.03;
  spacecraft_fsw_params_seal(p);
}
#endif

#ifdef ECI_GOLDEN
#include "spacecraft_fsw_vectors.h"
#ifdef SPACECRAFT_ECI_FOLLOWER
#define GV_IN SPACECRAFT_GV_FOLLOWER_IN
#define GV_TAU SPACECRAFT_GV_FOLLOWER_TAU
#define GV_STATUS SPACECRAFT_GV_FOLLOWER_STATUS
#define GV_DT SPACECRAFT_GV_DT_FOLLOWER
#else
#define GV_IN SPACECRAFT_GV_LEADER_IN
#define GV_TAU SPACECRAFT_GV_LEADER_TAU
#define GV_STATUS SPACECRAFT_GV_LEADER_STATUS
#define GV_DT SPACECRAFT_GV_DT_LEADER
#endif

int main(void) {
  int k, i, bad = 0;
  spacecraft_real *in = (spacecraft_real *)(void *)&spacecraft_eci_meas.in;
  CHECK((spacecraft_real)SPACECRAFT_ECI_DT == (spacecraft_real)GV_DT);
  CHECK(ECI_MsgRcv[0].mptr != 0 && ECI_MsgSnd[0].mptr != 0 && ECI_Events[0].eventID != 0 &&
        ECI_Flags[0].flag == &spacecraft_eci_flag_safe_mode);
  memset(&spacecraft_eci_params, 0, sizeof spacecraft_eci_params);
  for (i = 0; i < SPACECRAFT_FSW_N_PARAMS; ++i) {
    spacecraft_eci_params.value[i] = (spacecraft_real)SPACECRAFT_GV_TABLE[i];
  }
  spacecraft_fsw_params_seal(&spacecraft_eci_params);
  CHECK(ECI_ParamTable[0].tblvalfunc(&spacecraft_eci_params) == CFE_SUCCESS);
  ECI_INIT_FCN
  CHECK(spacecraft_eci_flag_param_rejected == 0);
  CHECK(sizeof spacecraft_eci_meas.in == sizeof GV_IN[0] / sizeof(double) * sizeof(spacecraft_real));
  for (k = 0; k < SPACECRAFT_GV_PERIODS; ++k) {
    if (k > 0 && GV_STATUS[k - 1] != 0) {  /* a new command message: leave safe mode */
      spacecraft_eci_cmd.seq += 1u;
      spacecraft_eci_cmd.cmd = SPACECRAFT_FSW_CMD_EXIT_SAFE_MODE;
      spacecraft_eci_cmd.arg = 0;
    }
    for (i = 0; i < (int)(sizeof GV_IN[0] / sizeof(double)); ++i) {
      in[i] = (spacecraft_real)GV_IN[k][i];
    }
    ECI_STEP_FCN
    if (memcmp(spacecraft_eci_torque.out.tau, GV_TAU[k], sizeof GV_TAU[k]) != 0 ||
        spacecraft_eci_tlm.tlm.status != GV_STATUS[k]) {
      if (bad++ == 0) fprintf(stderr, "golden period %d: tau or status differs\n", k);
    }
  }
  CHECK(bad == 0 && spacecraft_eci_tlm.tlm.ticks == (uint32_t)SPACECRAFT_GV_PERIODS);
  if (failures != 0) {
    fprintf(stderr, "eci-harness: %d of %d checks failed\n", failures, checks);
    return 1;
  }
  printf("eci-harness golden ok %d periods\n", k);
  return 0;
}
#else
int main(void) {
  spacecraft_fsw_params_t bad;
  spacecraft_leader_t est;
  spacecraft_leader_mask_t mask;
  spacecraft_gains_t g;
  spacecraft_limits_t lim;
  spacecraft_state_t x, dx;
  spacecraft_output_t o;
  spacecraft_real p[SPACECRAFT_NP] = {0.03, 0.06, 0.03};
  int k, i, n_rcv = 0, n_snd = 0, n_evt = 0;
  const spacecraft_real dt = (spacecraft_real)SPACECRAFT_ECI_DT;

  for (i = 0; ECI_MsgRcv[i].mptr != 0; ++i) ++n_rcv;
  for (i = 0; ECI_MsgSnd[i].mptr != 0; ++i) ++n_snd;
  for (i = 0; ECI_Events[i].eventID != 0; ++i) ++n_evt;
  CHECK(n_rcv == 2 && n_snd == 2 && n_evt == 5);
  CHECK(ECI_ParamTable[0].tblsize == sizeof(spacecraft_fsw_params_t) && ECI_ParamTable[1].tblptr == 0);
  CHECK(ECI_Flags[0].flag == &spacecraft_eci_flag_safe_mode);

  /* Table services: an out-of-range table is refused by the validation callback, with its event. */
  table(&bad);
  bad.value[SPACECRAFT_FSW_P_MU] = -1;
  spacecraft_fsw_params_seal(&bad);
  CHECK(ECI_ParamTable[0].tblvalfunc(&bad) < 0);
  CHECK(spacecraft_eci_evt_param_rejected == 1 && spacecraft_eci_evt_arg == SPACECRAFT_FSW_P_MU);
  table(&spacecraft_eci_params);
  CHECK(ECI_ParamTable[0].tblvalfunc(&spacecraft_eci_params) == CFE_SUCCESS);
  ECI_INIT_FCN
  CHECK(spacecraft_eci_flag_param_rejected == 0);

  memcpy(&g, spacecraft_eci_params.value, sizeof g);
  memcpy(&lim, spacecraft_eci_params.value + sizeof g / sizeof(spacecraft_real), sizeof lim);
  CHECK(spacecraft_leader_mask_init(SPACECRAFT_STRUCTURE_FULL, &mask) == SPACECRAFT_OK);
  memset(&est, 0, sizeof est);
  for (i = 0; i < SPACECRAFT_NQ; ++i) {
    x.q[i] = (spacecraft_real)0.2;
    x.qd[i] = (spacecraft_real)-0.1;
  }
  for (k = 0; k < 300; ++k) {  /* 300 scheduler ticks of a closed loop */
    for (i = 0; i < SPACECRAFT_NQ; ++i) {
      spacecraft_eci_meas.in.q[i] = x.q[i];
      spacecraft_eci_meas.in.qd[i] = x.qd[i];
      spacecraft_eci_meas.in.r[i] = (spacecraft_real)(37.5 * (k % 11) / 11.0);
    }
    ECI_STEP_FCN
    CHECK(spacecraft_leader_step(&x, spacecraft_eci_meas.in.r, &g, &lim, &mask, dt, &est, &o) ==
          SPACECRAFT_OK);
    CHECK(memcmp(spacecraft_eci_torque.out.tau, o.tau, sizeof o.tau) == 0);
    CHECK(spacecraft_plant(&x, o.tau, p, &dx) == SPACECRAFT_OK);
    for (i = 0; i < SPACECRAFT_NQ; ++i) {
      x.q[i] += dt * dx.q[i];
      x.qd[i] += dt * dx.qd[i];
    }
  }
  CHECK(spacecraft_eci_tlm.tlm.ticks == 300u && spacecraft_eci_tlm.tlm.refusals == 0u);
  CHECK(spacecraft_eci_flag_safe_mode == 0);

  /* A command message: applied once per sequence number. */
  spacecraft_eci_cmd.seq = 1u;
  spacecraft_eci_cmd.cmd = SPACECRAFT_FSW_CMD_SELECT_STRUCTURE;
  spacecraft_eci_cmd.arg = SPACECRAFT_STRUCTURE_MASKED;
  ECI_STEP_FCN
  CHECK(spacecraft_eci_evt_structure_selected == 1);
  ECI_STEP_FCN
  CHECK(spacecraft_eci_evt_structure_selected == 0);

  if (failures != 0) {
    fprintf(stderr, "eci-harness: %d of %d checks failed\n", failures, checks);
    return 1;
  }
  printf("eci-harness ok %d\n", checks);
  return 0;
}
#endif
