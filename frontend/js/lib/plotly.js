// plotly.js on demand. The vendored file is 4.8 MB and takes ~2.5 s to parse, so it is not in
// index.html: the first view that plots calls loadPlotly(), which adds the <script> once; later
// (and concurrent) callers share the same promise.

const PLOTLY_SRC = "/vendor/plotly-4.1.1.min.js"; // vendored, see vendor/README.md

let loading = null;

export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (loading) return loading;
  loading = new Promise((resolve, reject) => {
    const script = document.createElement("script");
    script.src = PLOTLY_SRC;
    script.async = true;
    script.onload = () => (window.Plotly ? resolve(window.Plotly)
      : reject(new Error(`${PLOTLY_SRC} loaded but defined no window.Plotly`)));
    script.onerror = () => {
      // Forget the failure so a later call can try again (e.g. after the server restarts).
      script.remove();
      loading = null;
      reject(new Error(`could not load ${PLOTLY_SRC}`));
    };
    document.head.append(script);
  });
  return loading;
}
