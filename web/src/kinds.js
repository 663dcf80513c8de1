// The eleven event kinds in the contract's order, each with a colour and a
// short label that stay the same in every view.
export const KINDS = [
  ['slip', '#c62828', 'slip'],
  ['braking_slip', '#ef6c00', 'braking'],
  ['blocking', '#5d4037', 'blocking'],
  ['pushed', '#6a1b9a', 'pushed'],
  ['wheel_lifted', '#00838f', 'lifted'],
  ['collision_landmark', '#283593', 'landmark'],
  ['collision_robot', '#1565c0', 'robot hit'],
  ['lateral_collision', '#ad1457', 'side hit'],
  ['reversal', '#2e7d32', 'reversal'],
  ['line_crossing', '#9e9d24', 'line'],
  ['uneven_ground', '#616161', 'uneven'],
];

const BY_NAME = new Map(KINDS.map(([name, colour, label]) => [name, { colour, label }]));

export const kindColour = (kind) => BY_NAME.get(kind)?.colour ?? '#8a8a8a';
export const kindLabel = (kind) => BY_NAME.get(kind)?.label ?? kind;
