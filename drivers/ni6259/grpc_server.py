"""NI's gRPC Device Server, NI-DAQmx service, for the cards this driver reaches.

nidaqmx reaches remote hardware through NI's gRPC Device Server (``Task(grpc_options=
GrpcSessionOptions(channel, name))``). This module serves that service — the servicer that
ships with nidaqmx (``nidaqmx._stubs.nidaqmx_pb2_grpc.NiDAQmxServicer``), on grpcio — over
the project's own :class:`~drivers.ni6259.task.Task`, so NI's unmodified client reads the
emulated NI-6259 cards (``hil emulate daq --grpc HOST:PORT``) with the same samples the
project's driver reads. DAQmx errors travel as NI's server sends them: the code in the
``ni-error`` trailing metadata, the message as the status details.

What a 6259's analog inputs do is served: tasks, voltage and thermocouple channels, sample
clock timing (finite, continuous; no clock = on-demand), thermocouples of every type DAQmx
offers in °C, °F, K or °R, start/stop/control, reads of
doubles (array and scalar), done/wait, Every-N-samples and Done events, and the task,
channel, timing and read attributes NI's examples get. The rest answers UNIMPLEMENTED, which
nidaqmx reports as "not supported by the NI gRPC Device Server being used".
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import logging
import threading
import time
from collections.abc import Callable
from concurrent import futures

from .channels import AIChannel, ChannelGroup
from .constants import (
    READ_ALL_AVAILABLE,
    AcquisitionType,
    CJCSource,
    DAQmxErrors,
    Edge,
    LoggingMode,
    LoggingOperation,
    Slope,
    TemperatureUnits,
    TerminalConfiguration,
    ThermocoupleType,
    VoltageUnits,
)
from .errors import DaqError, DaqReadError
from .scale import Scale
from .system import CanDevices
from .task import Task

log = logging.getLogger(__name__)

try:  # the service definition ships with nidaqmx; grpcio serves it
    import grpc
    import session_pb2  # nidaqmx's stubs import it at top level, as NI generates them
    from nidaqmx._stubs import nidaqmx_pb2 as pb
    from nidaqmx._stubs import nidaqmx_pb2_grpc as pb_grpc
except ImportError as exc:  # pragma: no cover - the extra is part of the test install
    raise ImportError("the gRPC device server needs nidaqmx[grpc] "
                      "(pip install 'flea-hil-bridge[grpc]')") from exc

#: NI-DAQmx 23.0, as the service reports its driver version (nidaqmx asks it first).
DRIVER_VERSION = {0x1272: 23, 0x1923: 0, 0x2F22: 0}
PRODUCT_TYPE = "PCI-6259"
#: nidaqmx's enumeration values the service reads and answers.
VOLTS, DEG_C = 10348, 10143
CHAN_TYPE_AI = 10100
MEAS_VOLTAGE, MEAS_THERMOCOUPLE = 10322, 10303
SAMPLE_CLOCK_TIMING, ON_DEMAND_TIMING = 10388, 10390
GROUP_BY_SCAN_NUMBER = 1
WAVEFORM_TIMING, WAVEFORM_EXTENDED_PROPERTIES = 1, 2
ACQUIRED_INTO_BUFFER = 1
#: DAQmx's texts for the codes the service raises itself (GetErrorString gives them back).
MESSAGES: dict[int, str] = {
    DAQmxErrors.INVALID_TASK: "Task specified is invalid or does not exist.",
    DAQmxErrors.DUPLICATE_TASK: "Task name specified conflicts with an existing task name.",
    DAQmxErrors.INVALID_ATTRIBUTE_VALUE: "Requested value is not a supported value for this "
                                         "property.",
    DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE: "Some or all of the samples requested have not yet "
                                           "been acquired.",
    DAQmxErrors.SAMPLES_NO_LONGER_AVAILABLE: "The application is not able to keep up with the "
                                             "hardware acquisition.",
    DAQmxErrors.SAMPLES_WILL_NEVER_BE_AVAILABLE: "Attempted to read a sample beyond the "
                                                 "final sample acquired.",
    DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT: "Specified property is not supported "
                                                         "by the device or is not applicable "
                                                         "to the task.",
    DAQmxErrors.READ_BUFFER_TOO_SMALL: "Buffer is too small to fit read data.",
    DAQmxErrors.RESOURCE_RESERVED: "The specified resource is reserved. The operation could not "
                                   "be completed as specified.",
}


class _Abort(Exception):
    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code

    @classmethod
    def of(cls, code: int) -> _Abort:
        """The error with DAQmx's own text for it."""
        return cls(code, MESSAGES[code])


def _daqmx(method: Callable) -> Callable:
    """Run a service call under the server's lock; a DaqError becomes NI's error reply."""

    @functools.wraps(method)
    def call(self: DaqmxService, request, context):
        try:
            with self.lock:
                return method(self, request, context)
        except (DaqError, _Abort) as exc:
            code = exc.error_code if isinstance(exc, DaqError) else exc.code
            metadata = [("ni-error", str(int(code)))]
            if isinstance(exc, DaqReadError):
                metadata.append(("ni-samps-per-chan-read", str(exc.samps_per_chan_read)))
            context.set_trailing_metadata(metadata)
            context.abort(grpc.StatusCode.UNKNOWN, str(exc).split("\nTask Name")[0])

    return call


def _raw(request, name: str) -> int:
    """An enum argument as nidaqmx sends it: the ``_raw`` twin, else the enum field."""
    raw = getattr(request, f"{name}_raw", 0)
    return int(raw) if raw else int(getattr(request, name, 0))


class DaqmxService(pb_grpc.NiDAQmxServicer):
    """The NI-DAQmx service over :class:`Task` objects on one CAN system."""

    def __init__(self, devices: CanDevices) -> None:
        self.devices = devices
        self.tasks: dict[str, Task] = {}
        #: one call at a time: tasks share the bus pump and a read may wait on it
        self.lock = threading.RLock()
        self._names = itertools.count()

    def _task(self, request) -> Task:
        task = self.tasks.get(request.task.name)
        if task is None:
            raise _Abort.of(DAQmxErrors.INVALID_TASK)
        return task

    # -- the system -------------------------------------------------------------------------

    @_daqmx
    def GetSystemInfoAttributeUInt32(self, request, context):  # noqa: N802 - NI's names
        """DAQmx's system attributes (the driver version's parts)."""
        value = DRIVER_VERSION.get(_raw(request, "attribute"))
        if value is None:
            raise _Abort.of(DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT)
        return pb.GetSystemInfoAttributeUInt32Response(value=value)

    @_daqmx
    def GetSystemInfoAttributeString(self, request, context):  # noqa: N802
        """DAQmx's system string attributes (the device names)."""
        if _raw(request, "attribute") == 0x193B:  # DevNames
            return pb.GetSystemInfoAttributeStringResponse(value=", ".join(self.devices.devices))
        raise _Abort.of(DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT)

    @_daqmx
    def GetDeviceAttributeString(self, request, context):  # noqa: N802
        """A device's string attributes (product type, serial number, channels)."""
        if request.device_name not in self.devices.devices:
            raise _Abort(DAQmxErrors.INVALID_DEVICE_ID, f"Device {request.device_name} "
                         "does not exist.")
        attribute = _raw(request, "attribute")
        if attribute == 0x0631:  # ProductType
            return pb.GetDeviceAttributeStringResponse(value=PRODUCT_TYPE)
        if attribute == 0x231E:  # AI_PhysicalChans
            chans = ", ".join(f"{request.device_name}/ai{i}" for i in range(32))
            return pb.GetDeviceAttributeStringResponse(value=chans)
        raise _Abort.of(DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT)

    @_daqmx
    def GetErrorString(self, request, context):  # noqa: N802
        """The text of a DAQmx error code."""
        text = MESSAGES.get(request.error_code, f"DAQmx error {request.error_code}.")
        return pb.GetErrorStringResponse(error_string=text)

    # -- tasks ------------------------------------------------------------------------------

    @_daqmx
    def CreateTask(self, request, context):  # noqa: N802
        """Create a task on the CAN cards under the session's name."""
        name = request.session_name or f"_unnamedTask<{next(self._names)}>"
        if name in self.tasks:
            raise _Abort.of(DAQmxErrors.DUPLICATE_TASK)
        self.tasks[name] = Task(name, devices=self.devices)
        return pb.CreateTaskResponse(task=session_pb2.Session(name=name),
                                     new_session_initialized=True)

    @_daqmx
    def ClearTask(self, request, context):  # noqa: N802
        """Clear a task: stop it and forget it."""
        task = self.tasks.pop(request.task.name, None)
        if task is not None:
            task.close()
        return pb.ClearTaskResponse()

    @_daqmx
    def StartTask(self, request, context):  # noqa: N802
        """Start the task."""
        self._task(request).start()
        return pb.StartTaskResponse()

    @_daqmx
    def StopTask(self, request, context):  # noqa: N802
        """Stop the task."""
        self._task(request).stop()
        return pb.StopTaskResponse()

    @_daqmx
    def TaskControl(self, request, context):  # noqa: N802
        """DAQmx's task control: start, stop, abort, verify, commit, reserve, unreserve."""
        self._task(request).control(_raw(request, "action"))
        return pb.TaskControlResponse()

    @_daqmx
    def IsTaskDone(self, request, context):  # noqa: N802
        """Whether the task's acquisition is done."""
        return pb.IsTaskDoneResponse(is_task_done=_done(self._task(request)))

    def WaitUntilTaskDone(self, request, context):  # noqa: N802
        """Wait outside the lock (other calls go on); a finite task ends at its count."""
        deadline = (None if request.time_to_wait < 0
                    else time.monotonic() + request.time_to_wait)
        while True:
            with self.lock:
                task = self.tasks.get(request.task.name)
                if task is None:
                    return self._abort(context, DAQmxErrors.INVALID_TASK)
                if _done(task):
                    return pb.WaitUntilTaskDoneResponse()
            if deadline is not None and time.monotonic() > deadline:
                return self._abort(context, DAQmxErrors.WAIT_UNTIL_DONE_DOES_NOT_INDICATE_DONE,
                                   "Wait Until Done did not indicate that the task was done "
                                   "within the specified timeout.")
            time.sleep(0.002)

    @staticmethod
    def _abort(context, code: int, message: str | None = None):
        context.set_trailing_metadata([("ni-error", str(int(code)))])
        context.abort(grpc.StatusCode.UNKNOWN, message or MESSAGES.get(code, ""))

    # -- channels and timing ----------------------------------------------------------------

    @_daqmx
    def CreateAIVoltageChan(self, request, context):  # noqa: N802
        """Add voltage channels to the task."""
        units = _raw(request, "units") or VOLTS
        if units not in VoltageUnits.__members__.values():
            raise _Abort(DAQmxErrors.INVALID_ATTRIBUTE_VALUE, "Voltage units not valid.")
        terminal = _raw(request, "terminal_config")
        self._task(request).ai_channels.add_ai_voltage_chan(
            request.physical_channel, request.name_to_assign_to_channel,
            TerminalConfiguration(terminal if terminal else -1),
            request.min_val, request.max_val, units=VoltageUnits(units),
            custom_scale_name=request.custom_scale_name)
        return pb.CreateAIVoltageChanResponse()

    # -- custom scales (the server's process keeps them, as DAQmx's does) ------------------

    @_daqmx
    def CreateLinScale(self, request, context):  # noqa: N802
        """Create a linear custom scale."""
        Scale.create_lin_scale(request.name, request.slope, request.y_intercept,
                               scaled_units=request.scaled_units)
        return pb.CreateLinScaleResponse()

    @_daqmx
    def CreateMapScale(self, request, context):  # noqa: N802
        """Create a map custom scale."""
        Scale.create_map_scale(request.name, request.prescaled_min, request.prescaled_max,
                               request.scaled_min, request.scaled_max,
                               scaled_units=request.scaled_units)
        return pb.CreateMapScaleResponse()

    @_daqmx
    def CreatePolynomialScale(self, request, context):  # noqa: N802
        """Create a polynomial custom scale."""
        Scale.create_polynomial_scale(request.name, list(request.forward_coeffs),
                                      list(request.reverse_coeffs),
                                      scaled_units=request.scaled_units)
        return pb.CreatePolynomialScaleResponse()

    @_daqmx
    def CreateTableScale(self, request, context):  # noqa: N802
        """Create a table custom scale."""
        Scale.create_table_scale(request.name, list(request.prescaled_vals),
                                 list(request.scaled_vals), scaled_units=request.scaled_units)
        return pb.CreateTableScaleResponse()

    @_daqmx
    def CalculateReversePolyCoeff(self, request, context):  # noqa: N802
        """The reverse coefficients of a polynomial scale."""
        coeffs = Scale.calculate_reverse_poly_coeff(
            list(request.forward_coeffs), request.min_val_x, request.max_val_x,
            request.num_points_to_compute, request.reverse_poly_order)
        return pb.CalculateReversePolyCoeffResponse(reverse_coeffs=coeffs)

    @_daqmx
    def CreateAIThrmcplChan(self, request, context):  # noqa: N802
        """Add thermocouple channels to the task."""
        units = _raw(request, "units") or DEG_C
        if units not in TemperatureUnits.__members__.values():
            raise _Abort(DAQmxErrors.INVALID_ATTRIBUTE_VALUE, "Temperature units not valid.")
        self._task(request).ai_channels.add_ai_thrmcpl_chan(
            request.physical_channel, request.name_to_assign_to_channel,
            request.min_val, request.max_val, units=TemperatureUnits(units),
            thermocouple_type=ThermocoupleType(_raw(request, "thermocouple_type")),
            cjc_source=CJCSource(_raw(request, "cjc_source")), cjc_val=request.cjc_val,
            cjc_channel=request.cjc_channel)
        return pb.CreateAIThrmcplChanResponse()

    @_daqmx
    def CfgSampClkTiming(self, request, context):  # noqa: N802
        """Configure the task's sample clock."""
        self._task(request).timing.cfg_samp_clk_timing(
            request.rate, request.source,
            sample_mode=AcquisitionType(_raw(request, "sample_mode")),
            samps_per_chan=request.samps_per_chan)
        return pb.CfgSampClkTimingResponse()

    @_daqmx
    def ConfigureLogging(self, request, context):  # noqa: N802
        """Configure the task's TDMS logging."""
        self._task(request).in_stream.configure_logging(
            request.file_path, LoggingMode(_raw(request, "logging_mode")),
            request.group_name, LoggingOperation(_raw(request, "operation")))
        return pb.ConfigureLoggingResponse()

    # -- triggers -----------------------------------------------------------------------

    @_daqmx
    def CfgAnlgEdgeStartTrig(self, request, context):  # noqa: N802
        """An analog edge start trigger."""
        self._task(request).triggers.start_trigger.cfg_anlg_edge_start_trig(
            request.trigger_source, Slope(_raw(request, "trigger_slope") or Slope.RISING),
            request.trigger_level)
        return pb.CfgAnlgEdgeStartTrigResponse()

    @_daqmx
    def CfgDigEdgeStartTrig(self, request, context):  # noqa: N802
        """A digital edge start trigger."""
        self._task(request).triggers.start_trigger.cfg_dig_edge_start_trig(
            request.trigger_source, Edge(_raw(request, "trigger_edge") or Edge.RISING))
        return pb.CfgDigEdgeStartTrigResponse()

    @_daqmx
    def DisableStartTrig(self, request, context):  # noqa: N802
        """No start trigger."""
        self._task(request).triggers.start_trigger.disable_start_trig()
        return pb.DisableStartTrigResponse()

    @_daqmx
    def CfgAnlgEdgeRefTrig(self, request, context):  # noqa: N802
        """An analog edge reference trigger."""
        self._task(request).triggers.reference_trigger.cfg_anlg_edge_ref_trig(
            request.trigger_source, request.pretrigger_samples,
            Slope(_raw(request, "trigger_slope") or Slope.RISING), request.trigger_level)
        return pb.CfgAnlgEdgeRefTrigResponse()

    @_daqmx
    def CfgDigEdgeRefTrig(self, request, context):  # noqa: N802
        """A digital edge reference trigger."""
        self._task(request).triggers.reference_trigger.cfg_dig_edge_ref_trig(
            request.trigger_source, request.pretrigger_samples,
            Edge(_raw(request, "trigger_edge") or Edge.RISING))
        return pb.CfgDigEdgeRefTrigResponse()

    @_daqmx
    def DisableRefTrig(self, request, context):  # noqa: N802
        """No reference trigger."""
        self._task(request).triggers.reference_trigger.disable_ref_trig()
        return pb.DisableRefTrigResponse()

    # -- reads --------------------------------------------------------------------------

    @_daqmx
    def ReadAnalogF64(self, request, context):  # noqa: N802
        """Read scaled samples, channel by channel (grouped by channel) or interleaved."""
        task = self._task(request)
        n = request.num_samps_per_chan
        data, _ = task._read_array(READ_ALL_AVAILABLE if n < 0 else n, request.timeout)
        n_ch, got = data.shape
        if got * n_ch > request.array_size_in_samps:
            raise _Abort.of(DAQmxErrors.READ_BUFFER_TOO_SMALL)
        flat = data.T.ravel() if _raw(request, "fill_mode") == GROUP_BY_SCAN_NUMBER else (
            data.ravel())
        return pb.ReadAnalogF64Response(read_array=flat.tolist(), samps_per_chan_read=got)

    @_daqmx
    def ReadRaw(self, request, context):  # noqa: N802
        """The 16-bit codes, scan-interleaved, as bytes (a 6259's raw format)."""
        task = self._task(request)
        n = request.num_samps_per_chan
        codes, _ = task._read_array(READ_ALL_AVAILABLE if n < 0 else n, request.timeout,
                                    raw=True)
        if codes.nbytes > request.array_size_in_bytes:
            raise _Abort.of(DAQmxErrors.READ_BUFFER_TOO_SMALL)
        return pb.ReadRawResponse(read_array=codes.astype("<i2").tobytes(),
                                  samps_read=codes.size // task.number_of_channels,
                                  num_bytes_per_samp=2)

    @_daqmx
    def ReadAnalogWaveforms(self, request, context):  # noqa: N802
        """One NI waveform per channel, with t0, Δt and NI's channel properties as asked."""
        from ni.protobuf.types.waveform_conversion import float64_analog_waveform_to_protobuf

        from .waveform import waveforms

        task = self._task(request)
        n = request.num_samps_per_chan
        data, first = task._read_array(READ_ALL_AVAILABLE if n < 0 else n, request.timeout)
        mode = _raw(request, "waveform_attribute_mode")
        out = []
        for wave in waveforms(task, data, first):
            if not mode & WAVEFORM_EXTENDED_PROPERTIES:
                wave.extended_properties.clear()
            if not mode & WAVEFORM_TIMING:
                from nitypes.waveform import Timing

                wave.timing = Timing.empty
            out.append(float64_analog_waveform_to_protobuf(wave))
        return pb.ReadAnalogWaveformsResponse(waveforms=out, samps_per_chan_read=data.shape[1])

    @_daqmx
    def ReadAnalogScalarF64(self, request, context):  # noqa: N802
        """Read one scaled sample of a one-channel task."""
        task = self._task(request)
        data, _ = task._read_array(1, request.timeout)
        return pb.ReadAnalogScalarF64Response(value=float(data[0, 0]))

    # -- events -------------------------------------------------------------------------

    def RegisterEveryNSamplesEvent(self, request, context):  # noqa: N802
        """A stream: one response each time another ``n_samples`` scans are in the buffer."""
        with self.lock:
            task = self.tasks.get(request.task.name)
        if task is None:
            self._abort(context, DAQmxErrors.INVALID_TASK)
        if _raw(request, "every_n_samples_event_type") != ACQUIRED_INTO_BUFFER:
            self._abort(context, DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                        "Only acquired-into-buffer events exist on an input task.")
        n = int(request.n_samples)
        if n <= 0:
            self._abort(context, DAQmxErrors.INVALID_ATTRIBUTE_VALUE)
        context.send_initial_metadata(())
        told = 0
        while context.is_active() and request.task.name in self.tasks:
            with self.lock:
                acquired = task.in_stream.total_samp_per_chan_acquired
                if task._running:
                    task._collect()
                    acquired = task.in_stream.total_samp_per_chan_acquired
            while acquired - told >= n:
                told += n
                yield pb.RegisterEveryNSamplesEventResponse(
                    every_n_samples_event_type_raw=ACQUIRED_INTO_BUFFER, n_samples=n)
            time.sleep(0.002)

    def RegisterDoneEvent(self, request, context):  # noqa: N802
        """A stream with one response when a finite acquisition has taken its count."""
        context.send_initial_metadata(())
        while context.is_active():
            with self.lock:
                task = self.tasks.get(request.task.name)
                if task is None:
                    return
                if task._running:
                    task._collect()
                done = task._running and _done(task)
            if done:
                yield pb.RegisterDoneEventResponse(status=0)
                return
            time.sleep(0.002)

    # -- attributes -----------------------------------------------------------------------

    def _channels(self, task: Task, channel: str) -> AIChannel | ChannelGroup:
        """The channels a request names (ranges as DAQmx flattens them), all if none."""
        try:
            return task.ai_channels.find(channel) if channel.strip() else task.ai_channels.all
        except KeyError:
            raise _Abort(DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                         f"Channel {channel!r} is not in the task.") from None

    def _attribute(self, kind: str, request) -> object:
        task = self._task(request)
        attribute = _raw(request, "attribute")
        getter = _ATTRIBUTES.get((kind, attribute))
        if getter is None:
            raise _Abort.of(DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT)
        if kind == "chan":
            chans = self._channels(task, getattr(request, "channel", ""))
            values = [getter(task, c) for c in (chans if isinstance(chans, ChannelGroup)
                                                 else [chans])]
            if any(v != values[0] for v in values[1:]):
                raise _Abort(DAQmxErrors.ASSOCIATED_CHANS_HAVE_CONFLICTING_PROPS,
                             "The value of the property differs between the channels.")
            return values[0]
        return getter(task)

    def _set_chan(self, request, value) -> None:
        task = self._task(request)
        name = _SETTABLE.get(_raw(request, "attribute"))
        if name is None:
            raise _Abort.of(DAQmxErrors.ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT)
        setattr(self._channels(task, request.channel), name, value)

    @_daqmx
    def SetChanAttributeDouble(self, request, context):  # noqa: N802
        """Set a channel's float attribute."""
        self._set_chan(request, request.value)
        return pb.SetChanAttributeDoubleResponse()

    @_daqmx
    def SetChanAttributeInt32(self, request, context):  # noqa: N802
        """Set a channel's integer attribute (its terminal configuration)."""
        self._set_chan(request, TerminalConfiguration(_raw(request, "value")))
        return pb.SetChanAttributeInt32Response()

    def _getter(kind: str, response: str, field: str = "value"):  # noqa: N805
        def call(self, request, context):
            value = self._attribute(kind, request)
            return getattr(pb, response)(**{field: value})

        return _daqmx(call)

    GetTaskAttributeString = _getter("task", "GetTaskAttributeStringResponse")
    GetTaskAttributeUInt32 = _getter("task", "GetTaskAttributeUInt32Response")
    GetTaskAttributeBool = _getter("task", "GetTaskAttributeBoolResponse")
    GetChanAttributeString = _getter("chan", "GetChanAttributeStringResponse")
    GetChanAttributeInt32 = _getter("chan", "GetChanAttributeInt32Response", "value_raw")
    GetChanAttributeDouble = _getter("chan", "GetChanAttributeDoubleResponse")
    GetChanAttributeUInt32 = _getter("chan", "GetChanAttributeUInt32Response")
    GetTimingAttributeDouble = _getter("timing", "GetTimingAttributeDoubleResponse")
    GetTimingAttributeInt32 = _getter("timing", "GetTimingAttributeInt32Response", "value_raw")
    GetTimingAttributeUInt64 = _getter("timing", "GetTimingAttributeUInt64Response")
    GetReadAttributeString = _getter("read", "GetReadAttributeStringResponse")
    GetReadAttributeUInt32 = _getter("read", "GetReadAttributeUInt32Response")
    GetReadAttributeUInt64 = _getter("read", "GetReadAttributeUInt64Response")
    GetReadAttributeBool = _getter("read", "GetReadAttributeBoolResponse")
    GetReadAttributeInt32 = _getter("read", "GetReadAttributeInt32Response", "value_raw")
    GetBufferAttributeUInt32 = _getter("buffer", "GetBufferAttributeUInt32Response")
    del _getter


def _done(task: Task) -> bool:
    """DAQmx's "task done": stopped, or a finite acquisition that has taken its scans."""
    return task.acquisition_done()


def _timing_type(task: Task) -> int:
    return ON_DEMAND_TIMING if task.on_demand else SAMPLE_CLOCK_TIMING


#: (attribute group, DAQmx attribute id) → value now, from the task (and channel).
_ATTRIBUTES: dict[tuple[str, int], Callable] = {
    ("task", 0x1276): lambda t: t.name,
    ("task", 0x1273): lambda t: ", ".join(t.channel_names),
    ("task", 0x2181): lambda t: t.number_of_channels,
    ("task", 0x230E): lambda t: ", ".join(sorted({c.device for c in t.ai_channels})),
    ("task", 0x1274): _done,
    ("chan", 0x187F): lambda t, c: CHAN_TYPE_AI,
    ("chan", 0x0695): lambda t, c: MEAS_THERMOCOUPLE if c.kind == "thermocouple"
    else MEAS_VOLTAGE,
    ("chan", 0x18F5): lambda t, c: c.physical_channel,
    ("chan", 0x1926): lambda t, c: "",
    ("chan", 0x17DD): lambda t, c: c.max_val,
    ("chan", 0x17DE): lambda t, c: c.min_val,
    ("chan", 0x1815): lambda t, c: c.ai_rng_high,
    ("chan", 0x1816): lambda t, c: c.ai_rng_low,
    ("chan", 0x1097): lambda t, c: c.ai_term_cfg.value,
    ("chan", 0x1094): lambda t, c: c.ai_voltage_units.value,
    ("chan", 0x17E0): lambda t, c: c.ai_custom_scale_name,
    ("chan", 0x22DA): lambda t, c: c.ai_raw_samp_size,
    ("chan", 0x1765): lambda t, c: c.ai_resolution,
    ("chan", 0x1034): lambda t, c: c.cjc_channel,
    ("chan", 0x1033): lambda t, c: c.temperature_units.value,
    ("chan", 0x1050): lambda t, c: ThermocoupleType[c.thermocouple_type].value,
    ("chan", 0x1035): lambda t, c: c.cjc_source.value,
    ("chan", 0x1036): lambda t, c: c.cjc,
    ("timing", 0x1344): lambda t: t.actual_rate or t.timing.samp_clk_rate,
    ("timing", 0x1300): lambda t: t.timing.samp_quant_samp_mode.value,
    ("timing", 0x1310): lambda t: t.timing.samp_quant_samp_per_chan,
    ("timing", 0x1347): _timing_type,
    ("read", 0x1223): lambda t: t.in_stream.avail_samp_per_chan if t._running else 0,
    ("read", 0x1221): lambda t: t.in_stream.curr_read_pos,
    ("read", 0x192A): lambda t: t.in_stream.total_samp_per_chan_acquired,
    ("read", 0x1823): lambda t: ", ".join(t.channel_names),
    ("read", 0x217B): lambda t: t.number_of_channels,
    ("read", 0x1215): lambda t: False,
    ("read", 0x1826): lambda t: True,
    ("read", 0x1211): lambda t: 10159,  # OverwriteMode: do not overwrite unread samples
    ("buffer", 0x186C): lambda t: t.in_stream.input_buf_size,
}


#: DAQmx attribute id → the channel property a Set…ChanAttribute call changes.
_SETTABLE = {0x17DD: "ai_max", 0x17DE: "ai_min", 0x1036: "ai_thrmcpl_cjc_val",
             0x1097: "ai_term_cfg"}


class DaqmxGrpcServer:
    """The service on a grpcio server at ``host:port`` (0: a free port), loopback by default."""

    def __init__(self, devices: CanDevices, host: str = "127.0.0.1", port: int = 0,
                 workers: int = 8) -> None:
        self.service = DaqmxService(devices)
        self.server = grpc.server(futures.ThreadPoolExecutor(max_workers=workers))
        pb_grpc.add_NiDAQmxServicer_to_server(self.service, self.server)
        self.port = self.server.add_insecure_port(f"{host}:{port}")
        if not self.port:
            raise OSError(f"cannot listen on {host}:{port} for the NI-DAQmx gRPC service")
        self.host = host
        self.server.start()

    @property
    def address(self) -> str:
        """The service's ``host:port``."""
        return f"{self.host}:{self.port}"

    def close(self) -> None:
        """Stop the service and close every task it created."""
        self.server.stop(grace=0.5).wait(2.0)
        with self.service.lock:
            for task in self.service.tasks.values():
                with contextlib.suppress(DaqError):  # a card gone quiet: close the rest
                    task.close()
            self.service.tasks.clear()


__all__ = ["DaqmxGrpcServer", "DaqmxService"]
