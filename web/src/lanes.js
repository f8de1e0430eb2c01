// The action-unit lanes under the picture: one row per channel that moves, with the playhead.
const LANE_H = 18;
const LABEL_W = 190;

function moving(shot) {
  return shot.channels.map((name, k) => ({ name, k }))
    .filter(({ k }) => shot.frames.some((row) => row.weights[k] > 1e-4));
}

export function drawLanes(canvas, shot, frame) {
  const lanes = moving(shot);
  const width = canvas.clientWidth || 900;
  const height = Math.max(LANE_H * lanes.length + 24, 60);
  if (canvas.width !== width) canvas.width = width;
  if (canvas.height !== height) { canvas.height = height; canvas.style.height = `${height}px`; }
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, width, height);
  const n = shot.frames.length;
  const x = (i) => LABEL_W + (i + 0.5) * (width - LABEL_W) / n;
  g.font = "11px system-ui, sans-serif";
  lanes.forEach(({ name, k }, row) => {
    const top = 4 + row * LANE_H;
    g.fillStyle = row % 2 ? "#24262b" : "#1e2024";
    g.fillRect(0, top, width, LANE_H);
    g.fillStyle = "#c9cbd3";
    g.fillText(name, 6, top + 13);
    g.beginPath();
    g.moveTo(x(0), top + LANE_H - 1);
    shot.frames.forEach((r, i) => g.lineTo(x(i), top + LANE_H - 1 - r.weights[k] * (LANE_H - 3)));
    g.lineTo(x(n - 1), top + LANE_H - 1);
    g.closePath();
    g.fillStyle = "#5aa9e6";
    g.fill();
  });
  const base = 4 + lanes.length * LANE_H;
  g.fillStyle = "#9aa";
  let last = null;
  shot.frames.forEach((r, i) => {
    if (r.phoneme && r.phoneme !== last) g.fillText(r.phoneme, x(i) - 3, base + 14);
    last = r.phoneme;
  });
  g.strokeStyle = "#ffb347";
  g.lineWidth = 2;
  g.beginPath();
  g.moveTo(x(frame), 0);
  g.lineTo(x(frame), height);
  g.stroke();
}

export function laneFrameAt(canvas, shot, event) {
  const rect = canvas.getBoundingClientRect();
  const n = shot.frames.length;
  const u = (event.clientX - rect.left - LABEL_W) / (rect.width - LABEL_W);
  return Math.max(0, Math.min(n - 1, Math.floor(u * n)));
}
