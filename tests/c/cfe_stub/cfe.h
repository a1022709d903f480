/* Minimal stand-ins for the cFE types the generated ECI glue touches (the real cfe.h comes with a
 * cFS mission; as fprime_cfs does for cFE, the glue's logic is compiled and run against these). */
#ifndef CFE_STUB_H
#define CFE_STUB_H
#include <stdint.h>
typedef int32_t int32;
typedef uint32_t uint32;
typedef struct { uint8_t bytes[16]; } CFE_MSG_TelemetryHeader_t;
typedef struct { uint8_t bytes[8]; } CFE_MSG_CommandHeader_t;
typedef int32 (*CFE_TBL_CallbackFuncPtr_t)(void *TblPtr);
#define CFE_SUCCESS ((int32)0)
#define CFE_EVS_EventType_INFORMATION 2
#define CFE_EVS_EventType_ERROR 3
#endif
