// The live viewer served at `/`: one self-contained page (no external scripts: a cell's network
// is often offline). The server writes the latest result into the page (ViewerPage's /*LATEST*/),
// so the first paint shows it; the page then follows /v1/events (server-sent events); the
// picture is /v1/view/latest.jpg, drawn by the server (eval/overlay.h).
#include "pickpose/server/page.h"

namespace pickpose {

namespace {
const char* kPage = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>pickpose live</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{font:14px/1.4 system-ui,sans-serif;margin:0;background:#111;color:#ddd}
header{padding:8px 16px;background:#222;display:flex;gap:24px;align-items:baseline}
header h1{font-size:18px;margin:0;color:#fff}
#state.live{color:#7c7} #state.down{color:#e66}
main{display:flex;flex-wrap:wrap;gap:16px;padding:16px}
#view{flex:1 1 640px;max-width:960px} #view img{width:100%;background:#000;border:1px solid #333}
aside{flex:1 1 360px} table{border-collapse:collapse;width:100%;margin-bottom:16px}
th,td{padding:3px 8px;border-bottom:1px solid #333;text-align:right} th{color:#999;font-weight:normal}
td.obj{text-align:left} .sw{display:inline-block;width:10px;height:10px;margin-right:6px;border-radius:2px}
canvas{width:100%;height:140px;background:#181818;border:1px solid #333}
.muted{color:#888}
</style></head><body>
<header><h1>pickpose live</h1><span id="state" class="down">connecting</span>
<span>frame <b id="seq">-</b> <span id="source" class="muted"></span></span>
<span>method <b id="method">-</b></span><span id="version" class="muted"></span></header>
<main><section id="view"><img id="frame" alt="latest frame with detections"></section>
<aside>
<h3>Detections</h3>
<table id="detections"><thead><tr><th>#</th><th class="obj">object</th><th>score</th><th>x mm</th><th>y mm</th><th>z mm</th><th>photo</th><th>grasp</th></tr></thead><tbody></tbody></table>
<h3>Timings (ms)</h3>
<table id="timings"><tbody></tbody></table>
<h3>Latency (total ms, latest 120)</h3>
<canvas id="latency" width="480" height="140"></canvas>
<p class="muted" id="counts"></p>
</aside></main>
<script>
const latestAtLoad=/*LATEST*/null;
const palette=['#00e676','#ffc400','#ff4081','#29b6f6','#b388ff','#ff7043'];
const latencies=[];
function cell(text,cls){const td=document.createElement('td');td.textContent=text;if(cls)td.className=cls;return td;}
function show(e){
  if(!e||!e.seq)return;
  document.getElementById('seq').textContent=e.seq;
  document.getElementById('source').textContent=e.source||'';
  document.getElementById('method').textContent=e.method||'-';
  document.getElementById('frame').src='/v1/view/latest.jpg?seq='+e.seq;
  const body=document.querySelector('#detections tbody');body.replaceChildren();
  (e.detections||[]).forEach((d,i)=>{
    const tr=document.createElement('tr');tr.className='detection';tr.dataset.objId=d.obj_id;
    tr.appendChild(cell(i+1));
    const o=cell('','obj');const sw=document.createElement('span');sw.className='sw';
    sw.style.background=i<10?palette[i%palette.length]:'#555';o.appendChild(sw);o.appendChild(document.createTextNode('obj '+d.obj_id));tr.appendChild(o);
    tr.appendChild(cell(d.score.toFixed(3)));
    d.camera_from_object.t.forEach(v=>tr.appendChild(cell((v*1000).toFixed(1))));
    tr.appendChild(cell(d.photo?d.photo.verdict:'-'));
    tr.appendChild(cell(d.grasp?(d.grasp.feasible?'ok':'no'):'-'));
    body.appendChild(tr);
  });
  const tb=document.querySelector('#timings tbody');tb.replaceChildren();
  Object.entries(e.timings_ms||{}).forEach(([k,v])=>{const tr=document.createElement('tr');tr.appendChild(cell(k,'obj'));tr.appendChild(cell(v.toFixed(1)));tb.appendChild(tr);});
  if(e.timings_ms&&e.timings_ms.total!==undefined){latencies.push(e.timings_ms.total);if(latencies.length>120)latencies.shift();chart();}
  if(e.stream)document.getElementById('counts').textContent='stream '+e.stream.client+': received '+e.stream.received+', processed '+e.stream.processed+', dropped '+e.stream.dropped;
}
function chart(){
  const c=document.getElementById('latency'),g=c.getContext('2d');g.clearRect(0,0,c.width,c.height);
  const max=Math.max(1,...latencies)*1.1;g.strokeStyle='#444';g.fillStyle='#888';g.font='11px sans-serif';
  g.fillText(max.toFixed(0)+' ms',4,12);g.beginPath();g.strokeStyle='#00e676';
  latencies.forEach((v,i)=>{const x=i*(c.width-1)/119,y=c.height-v/max*c.height;i?g.lineTo(x,y):g.moveTo(x,y);});g.stroke();
}
async function start(){
  show(latestAtLoad);
  try{const h=await (await fetch('/v1/health')).json();document.getElementById('version').textContent=h.version;}catch(err){}
  if(!latestAtLoad)try{show(await (await fetch('/v1/events/latest')).json());}catch(err){}
  const es=new EventSource('/v1/events');const st=document.getElementById('state');
  es.onopen=()=>{st.textContent='live';st.className='live';};
  es.onerror=()=>{st.textContent='reconnecting';st.className='down';};
  es.addEventListener('detection',m=>show(JSON.parse(m.data)));
}
start();
</script></body></html>
)HTML";
}  // namespace

std::string ViewerPage(const std::string& latest_event) {
  std::string page = kPage;
  // Inside <script>, "</" could close the element: JSON allows "<\/" for it.
  std::string state;
  for (std::size_t i = 0; i < latest_event.size(); ++i) {
    if (latest_event[i] == '<' && i + 1 < latest_event.size() && latest_event[i + 1] == '/') {
      state += "<\\/";
      ++i;
      continue;
    }
    state += latest_event[i];
  }
  const std::string marker = "/*LATEST*/null";
  page.replace(page.find(marker), marker.size(), state.empty() ? "null" : state);
  return page;
}

}  // namespace pickpose
