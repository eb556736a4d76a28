// Colour presets for the transfer function: they replace the colour points and keep the opacity.
const ramp = (...stops) => stops.map(([x, r, g, b]) => ({ x, rgb: [r, g, b] }));

export const COLOUR_MAPS = {
  grey: ramp([0, 0, 0, 0], [1, 1, 1, 1]),
  bone: ramp([0, 0, 0, 0.02], [0.375, 0.33, 0.33, 0.45], [0.75, 0.65, 0.78, 0.78], [1, 1, 1, 1]),
  hot: ramp([0, 0.04, 0, 0], [0.37, 1, 0, 0], [0.75, 1, 1, 0], [1, 1, 1, 1]),
  'cool-warm': ramp([0, 0.23, 0.3, 0.75], [0.5, 0.87, 0.87, 0.87], [1, 0.71, 0.02, 0.15]),
  viridis: ramp([0, 0.27, 0, 0.33], [0.25, 0.23, 0.32, 0.55], [0.5, 0.13, 0.57, 0.55], [0.75, 0.37, 0.79, 0.38], [1, 0.99, 0.91, 0.14]),
  tissue: ramp([0, 0, 0, 0], [0.2, 0.9, 0.55, 0.45], [0.45, 0.95, 0.85, 0.75], [1, 1, 1, 0.95]),
};
