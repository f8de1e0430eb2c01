// Live mode: a `diviseme serve` WebSocket (diviseme.StreamProtocol.1). Sound chunks are scheduled
// on one AudioContext clock and each frame is shown when that clock reaches its time.
const PROTOCOL = "diviseme.StreamProtocol.1";

function pcmBuffer(context, message) {
  const bytes = Uint8Array.from(atob(message.data), (c) => c.charCodeAt(0));
  const pcm = new Int16Array(bytes.buffer, 0, Math.floor(bytes.length / 2));
  const buffer = context.createBuffer(1, Math.max(pcm.length, 1), message.rate);
  const channel = buffer.getChannelData(0);
  for (let i = 0; i < pcm.length; i += 1) channel[i] = pcm[i] / 32768;
  return buffer;
}

// The microphone as the server's live audio: 16 kHz mono (the AudioContext resamples the
// device), 16-bit little-endian PCM, one binary message per 512 samples (32 ms).
const MIC_RATE = 16000;
const MIC_BLOCK = 512;

async function streamMicrophone(socket, on) {
  const media = await navigator.mediaDevices.getUserMedia({
    audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
  });
  const context = new AudioContext({ sampleRate: MIC_RATE });
  const source = context.createMediaStreamSource(media);
  const tap = context.createScriptProcessor(MIC_BLOCK, 1, 1);
  const mute = context.createGain();
  mute.gain.value = 0;  // the processor runs only when connected to the output: silently
  // provisional frames: the head follows the speaker within a frame or two of the sound
  // instead of waiting for the recognition to settle; final frames replace them
  socket.send(JSON.stringify({ type: "listen", rate: MIC_RATE, encoding: "pcm_s16le", provisional: true }));
  const started = context.currentTime;
  tap.onaudioprocess = (event) => {
    if (socket.readyState !== WebSocket.OPEN) return;
    const input = event.inputBuffer.getChannelData(0);
    const pcm = new Int16Array(input.length);
    for (let i = 0; i < input.length; i += 1) {
      const x = Math.max(-1, Math.min(1, input[i]));
      pcm[i] = x < 0 ? Math.round(x * 32768) : Math.round(x * 32767);
    }
    socket.send(pcm.buffer);  // little-endian on every platform a browser runs on
  };
  source.connect(tap);
  tap.connect(mute);
  mute.connect(context.destination);
  on.status("listening to the microphone");
  return {
    started,
    context,
    stop() {
      tap.disconnect();
      source.disconnect();
      media.getTracks().forEach((track) => track.stop());
      context.close();
    },
  };
}

export function connectLive(url, text, on, options = {}) {
  let socket;
  try {
    socket = new WebSocket(url);
  } catch (error) {
    on.status(`cannot connect: ${error.message}`);
    setTimeout(on.closed, 0);
    return { close() {} };
  }
  const context = new AudioContext();
  const queue = [];
  let origin = null;  // AudioContext time of the utterance's 0 s, set by its first sound
  let fresh = true;  // the next sound starts an utterance
  let ready = null;
  let running = true;
  const counts = { received: 0, shown: 0, ended: 0, provisional: 0, replaced: 0 };
  let shown = null;  // the frame on the head

  function display(message) {
    shown = message;
    counts.shown += 1;
    on.frame(message, ready);
  }

  // Queue a frame in time order; a later message for the same frame replaces the queued one
  // (a final frame its provisional one; a provisional frame never replaces a final one).
  function enqueue(message) {
    const same = queue.findIndex((m) => m.frame === message.frame);
    if (same >= 0) {
      if (message.provisional && !queue[same].provisional) return;
      queue[same] = message;
    } else {
      const after = queue.findIndex((m) => m.time > message.time);
      queue.splice(after < 0 ? queue.length : after, 0, message);
    }
  }

  // The head follows the newest frame whose time has come: a final frame for a time already
  // past replaces the provisional one on the head only when that is the frame shown.
  function show() {
    if (!running) return;
    const now = origin === null ? Infinity : context.currentTime - origin;
    let latest = null;
    while (queue.length && queue[0].time <= now) {
      const next = queue.shift();
      if (!latest || next.time >= latest.time) latest = next;
    }
    if (latest && (!shown || latest.time > shown.time
                   || (latest.frame === shown.frame && shown.provisional && !latest.provisional))) {
      display(latest);
    }
    requestAnimationFrame(show);
  }

  on.status(`connecting to ${url}`);
  let microphone = null;
  socket.addEventListener("open", () => {
    on.status("connected");
    if (options.microphone) {
      streamMicrophone(socket, on).then((mic) => {
        microphone = mic;
        origin = context.currentTime;  // the utterance's 0 s: its first sample, now
        fresh = false;
      }).catch((error) => {
        on.status(`no microphone: ${error.message}`);
        socket.close();
      });
    } else if (text) {
      socket.send(JSON.stringify({ type: "text", text }));
    }
  });
  socket.addEventListener("message", (event) => {
    let message;
    try { message = JSON.parse(event.data); } catch { return; }
    if (message.type === "ready") {
      if (message.protocol !== PROTOCOL) on.status(`server speaks ${message.protocol}; this page reads ${PROTOCOL}`);
      ready = message;
    } else if (message.type === "audio") {
      if (fresh) origin = context.currentTime + 0.15;
      fresh = false;
      const source = context.createBufferSource();
      source.buffer = pcmBuffer(context, message);
      source.connect(context.destination);
      source.start(origin + message.start);
    } else if (message.type === "frame") {
      if (message.provisional) {
        counts.provisional += 1;
      } else {
        counts.received += 1;
        if (shown && shown.provisional && shown.frame === message.frame) counts.replaced += 1;
        if (on.received) on.received(message);  // the timeline holds final frames only
      }
      enqueue(message);
    } else if (message.type === "end") {
      counts.ended += 1;
      fresh = true;
      on.status(`utterance done: ${message.frames ?? "?"} frames`);
    } else if (message.type === "error") {
      on.status(`server: ${message.field ? `${message.field}: ` : ""}${message.message}`);
    }
  });
  socket.addEventListener("close", () => {
    on.status("offline");
    if (microphone) microphone.stop();
    setTimeout(() => { running = false; context.close(); on.closed(); }, 0);
  });
  socket.addEventListener("error", () => on.status(`cannot reach ${url}`));
  requestAnimationFrame(show);
  return { close: () => socket.close(), counts: () => ({ ...counts, queued: queue.length }) };
}
