// The live stream (/api/v1/live): one WebSocket, opened again by itself with
// a growing pause when the server goes away, and the connection state shown.

const MAX_RETRY_MS = 5000;

/**
 * Connects and calls `onMessage(message)` for every frame, `onState(state)`
 * with 'connecting', 'live' or 'lost', and `onOpen()` after every (re)connect
 * so the page can reload what it missed.
 */
export function connectLive({ onMessage, onState, onOpen, query = '' }) {
  let retryMs = 250;
  let socket = null;
  const open = () => {
    onState('connecting');
    const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
    socket = new WebSocket(`${scheme}://${location.host}/api/v1/live${query}`);
    socket.onopen = () => {
      retryMs = 250;
      onState('live');
      onOpen();
    };
    socket.onmessage = (frame) => {
      let message;
      try {
        message = JSON.parse(frame.data);
      } catch {
        return;
      }
      onMessage(message);
    };
    socket.onclose = () => {
      onState('lost');
      setTimeout(open, retryMs);
      retryMs = Math.min(retryMs * 2, MAX_RETRY_MS);
    };
  };
  open();
  return { send: (object) => socket?.readyState === 1 && socket.send(JSON.stringify(object)) };
}
