// uPlot, from the minified build that index.html loads as a classic script
// (the package ships no minified ES module; the page-weight budget needs it).
export default window.uPlot;
