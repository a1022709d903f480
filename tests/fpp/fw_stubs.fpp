# Small stand-ins for the F' framework definitions the generated model refers to (Fw and Svc ports,
# the Fw* id types): enough for fpp-check and fpp-to-cpp to analyze and translate the model
# without the framework. A deployment uses the framework's own definitions.
type FwChanIdType = U32
type FwEventIdType = U32
type FwOpcodeType = U32
type FwPrmIdType = U32
type FwIndexType = I16
type FwSizeType = U64
type FwSizeStoreType = U16
type FwEnumStoreType = I32
type FwTimeBaseStoreType = U16
type FwTimeContextStoreType = U8
type FwPacketDescriptorType = U32
type FwTlmPacketizeIdType = U16
type FwDpIdType = U32
type FwDpPriorityType = U32
type FwSignedSizeType = I64
type FwTraceIdType = U32
module Fw {
  type CmdArgBuffer
  port CmdReg(opCode: FwOpcodeType)
  port Cmd(opCode: FwOpcodeType, cmdSeq: U32, ref args: CmdArgBuffer)
  enum CmdResponse : U8 { OK = 0, INVALID_OPCODE = 1, VALIDATION_ERROR = 2, FORMAT_ERROR = 3, EXECUTION_ERROR = 4, BUSY = 5 }
  port CmdResponse(opCode: FwOpcodeType, cmdSeq: U32, response: CmdResponse)
  type Time
  port Time(ref $time: Fw.Time)
  type LogBuffer
  type TextLogString
  enum LogSeverity { FATAL = 1, WARNING_HI = 2, WARNING_LO = 3, COMMAND = 4, ACTIVITY_HI = 5, ACTIVITY_LO = 6, DIAGNOSTIC = 7 }
  port Log($id: FwEventIdType, ref timeTag: Fw.Time, $severity: LogSeverity, ref args: LogBuffer)
  port LogText($id: FwEventIdType, ref timeTag: Fw.Time, $severity: LogSeverity, ref $text: Fw.TextLogString)
  type TlmBuffer
  port Tlm($id: FwChanIdType, ref timeTag: Fw.Time, ref val: TlmBuffer)
  type ParamBuffer
  enum ParamValid { UNINIT = 0, VALID = 1, INVALID = 2, DEFAULT = 3 }
  port PrmGet($id: FwPrmIdType, ref val: ParamBuffer) -> ParamValid
  port PrmSet($id: FwPrmIdType, ref val: ParamBuffer)
}
module Svc {
  port Sched(context: U32)
}
