// Live mode: frames from a running `diviseme serve` over WebSocket, applied as they arrive.
export function connectLive(url, text, on) {
  let socket;
  try {
    socket = new WebSocket(url);
  } catch (error) {
    on.status(`cannot connect: ${error.message}`);
    setTimeout(on.closed, 0);
    return { close() {} };
  }
  on.status(`connecting to ${url}`);
  socket.addEventListener("open", () => {
    on.status("connected");
    if (text) socket.send(JSON.stringify({ type: "text", text }));
  });
  socket.addEventListener("message", (event) => {
    let message;
    try { message = JSON.parse(event.data); } catch { return; }
    if (message.type === "frame") on.frame(message);
    else if (message.type === "error") on.status(`server: ${message.message}`);
  });
  socket.addEventListener("close", () => { on.status("offline"); on.closed(); });
  socket.addEventListener("error", () => on.status(`cannot reach ${url}`));
  return { close: () => socket.close() };
}
