// The screenshot button: the 3D view's canvas as a PNG file (its backing pixels, as rendered).
import { download } from './tf-file.js';

export function saveScreenshot(canvas, name) {
  return new Promise((resolve, reject) => {
    canvas.toBlob((blob) => {
      if (!blob) { reject(new Error('the canvas could not be encoded')); return; }
      download(name, blob);
      resolve(blob);
    }, 'image/png');
  });
}
